"""The client against a real `granflow serve` (conftest.py starts it on port 0 with a token)."""

import json
import pathlib
import pickle
import socket
import threading

import pytest

from granflow_client import Client, Done, GranflowError, Positions, Profile, Progress, Q6, Status, Stress

ROOT = pathlib.Path(__file__).resolve().parents[3]


def quick_couette(t_star=20.0, seed=1):
    """The README's quick Couette cell (1000 spheres, ~1 s), its layers and a decimated snapshot streamed."""
    spec = json.loads((ROOT / "examples" / "quick-couette.json").read_text())
    spec["run"]["until"] = {"t_star": t_star}
    spec["run"]["seed"] = seed
    spec["observe"]["profiles"] = {"every_t_star": 5.0, "bins": 30, "positions": 300}
    return spec


def test_submit_and_stream_to_the_end(client):
    job = client.submit(quick_couette())
    events = list(job.stream())
    assert isinstance(events[-1], Done)
    ids = [e.id for e in events]
    assert ids == sorted(set(ids)), "ids rise, none repeated"
    statuses = [e.status for e in events if isinstance(e, Status)]
    assert statuses[-1] == "succeeded" and "running" in statuses
    assert any(isinstance(e, Progress) for e in events)

    # the stream holds every stress bin of the result file, in order, to the bit
    streamed = [row for e in events if isinstance(e, Stress) for row in e.rows]
    stress = job.frame("stress")
    assert len(streamed) == len(stress) == 400, "t* = 20 in bins of 0.05"
    assert [r[0] for r in streamed] == list(stress["t_star"])
    assert [r[1] for r in streamed] == list(stress["p_star_top"])

    # Q6 and the profiles: every row of q6.csv and profiles.csv
    q6 = [e for e in events if isinstance(e, Q6)]
    assert [e.q6 for e in q6] == list(job.frame("q6")["q6"])
    profiles = [e for e in events if isinstance(e, Profile)]
    table = job.frame("profiles")
    assert [p.t_star for p in profiles] == sorted(set(table["t_star"])) and len(profiles) == 5, "t* = 0, 5, ..., 20"
    for p in profiles:
        rows = table[table["t_star"] == p.t_star]
        assert len(p.rows) == len(rows) == 30
        assert p.column("solid_fraction") == list(rows["solid_fraction"])
        assert 0 < sum(p.column("solid_fraction")) / 30 < 0.74
    positions = [e for e in events if isinstance(e, Positions)]
    assert len(positions) == len(profiles)
    edge = max(abs(z) for z in table["z_star"]) + 1.0 / 30
    for s in positions:
        assert s.every == 4 and len(s.z_star) == 250, "1000 spheres, every 4th: at most 300"
        assert len(s.y_star) == len(s.vx_star) == len(s.solid_like) == 250
        assert all(abs(z) <= edge for z in s.z_star), "Z* as the profiles', from mid-gap"
        assert all(-1.5 <= v <= 1.5 for v in s.vx_star), "V*x between the plates' ±1, and a little beyond"


class CuttingProxy:
    """Relays one port to the server, and cuts the first stream after a few kilobytes."""

    def __init__(self, target, cut_after=3000):
        host, port = target.removeprefix("http://").split(":")
        self.target = (host, int(port))
        self.cut_after, self.cuts = cut_after, 0
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.url = "http://127.0.0.1:%d" % self.listener.getsockname()[1]
        threading.Thread(target=self.accept, daemon=True).start()

    def accept(self):
        while True:
            downstream, _ = self.listener.accept()
            upstream = socket.create_connection(self.target)
            threading.Thread(target=self.pump, args=(downstream, upstream, None), daemon=True).start()
            threading.Thread(target=self.pump, args=(upstream, downstream, self.cut_after), daemon=True).start()

    def pump(self, source, sink, limit):
        """Copies source to sink; with a limit, cuts once an event stream has sent more."""
        streamed = None
        try:
            while data := source.recv(4096):
                sink.sendall(data)
                if limit is not None and streamed is None and b"text/event-stream" in data:
                    streamed = 0
                if streamed is not None:
                    streamed += len(data)
                    if streamed > limit and self.cuts == 0:
                        self.cuts += 1
                        break
        except OSError:
            pass
        for s in (source, sink):
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            s.close()


def test_a_cut_stream_resumes_where_it_broke(client, server):
    job = client.submit(quick_couette(t_star=20.0, seed=2))
    job.wait(120)
    whole = list(job.stream())
    proxy = CuttingProxy(server.url)
    from conftest import TOKEN

    with Client(proxy.url, token=TOKEN) as through:
        resumed = list(through.job(job.id).stream())
    assert proxy.cuts == 1, "the proxy cut the stream once"
    assert [e.id for e in resumed] == [e.id for e in whole], "nothing lost, nothing repeated"
    assert resumed == whole


def test_cancel_a_running_job(client):
    job = client.submit(quick_couette(t_star=5000.0, seed=3))
    for event in job.stream():
        if isinstance(event, Progress):
            break
    assert job.cancel() in ("canceled", "running")
    assert job.wait(60) == "canceled"


def test_files_download_and_summary(client, tmp_path):
    job = client.submit(quick_couette(t_star=10.0, seed=4))
    assert job.wait(120) == "succeeded"
    files = {f.name: f for f in job.files()}
    assert files["summary.json"].kind == "summary" and files["summary.json"].media_type == "application/json"
    assert files["stress.csv"].kind == "series" and files["fig_stress.png"].media_type == "image/png"
    path = job.download("stress.csv", tmp_path)
    assert path.stat().st_size == files["stress.csv"].bytes
    summary = job.summary()
    assert summary.status == "succeeded" and summary.collisions > 0
    assert summary.t_star == pytest.approx(10.0)
    assert job.frame("stress.parquet").shape == job.frame("stress").shape
    with pytest.raises(GranflowError) as no_table:
        job.frame("summary.json")
    assert no_table.value.code == "invalid" and "profiles" in no_table.value.message


def test_a_refused_spec_names_its_field_and_range(client):
    spec = quick_couette()
    spec["scene"]["solid_fraction"] = 0.9
    for call in (client.validate, client.submit):
        with pytest.raises(GranflowError) as refused:
            call(spec)
        e = refused.value
        assert (e.code, e.status, e.path) == ("invalid", 422, "scene.solid_fraction")
        assert e.errors[0].value == 0.9 and e.allowed
        assert pickle.loads(pickle.dumps(e)) == e, "it crosses process boundaries whole"
    with pytest.raises(GranflowError) as missing:
        client.job("job-does-not-exist").status()
    assert (missing.value.code, missing.value.status) == ("not_found", 404)


def test_a_wrong_token_is_refused(server):
    with Client(server.url, token="wrong") as c, pytest.raises(GranflowError) as refused:
        list(c.jobs())
    assert (refused.value.code, refused.value.status) == ("unauthorized", 401)


def test_a_sweeps_table_is_a_frame(client):
    base = json.loads((ROOT / "examples" / "box-elastic.json").read_text())
    base["scene"]["particles"] = 500
    base["run"]["until"] = {"collisions_per_particle": 20}
    sweep = client.sweep(base, {"scene.solid_fraction": [0.2, 0.3], "run.seed": {"count": 2}})
    assert sweep.wait(120)["finished"]
    table = sweep.table(["collisions", "pressure_reduced"])
    assert len(table) == 4
    assert sorted(set(table["scene.solid_fraction"])) == [0.2, 0.3]
    assert (table["collisions"] == 500 * 20 / 2).all()
    denser = table.groupby("scene.solid_fraction")["pressure_reduced"].mean()
    assert denser[0.3] > denser[0.2], "the denser gas presses harder"


def test_a_studys_cases_by_status(client):
    """Two cases keyed as `granflow study --store` keys them; an unknown study is not_found."""
    for case in ["order", "central"]:
        client.submit(quick_couette(t_star=1.0, seed=7), idempotency_key=f"study/demo/{case}/0123456789abcdef").wait(60)
    shown = client.study("demo")
    assert (shown["cases"], shown["status"]["succeeded"], shown["finished"]) == (2, 2, True)
    assert [c["case"] for c in shown["jobs"]] == ["order", "central"]
    assert "demo" in [s["name"] for s in client.studies()]
    with pytest.raises(GranflowError) as missing:
        client.study("no-such-study")
    assert (missing.value.code, missing.value.status) == ("not_found", 404)


def test_jobs_page_newest_first(client):
    made = [client.submit(quick_couette(t_star=1.0, seed=10 + k)).id for k in range(3)]
    listed = [j.id for j in client.jobs(page_size=2)]
    assert [i for i in listed if i in made] == made[::-1]


def test_the_readmes_python_example_runs(server):
    """The README's quick start in Python, as written but for the server's address."""
    readme = (ROOT / "README.md").read_text()
    block = readme.split("```python\n", 1)[1].split("```", 1)[0]
    assert len(block.strip().splitlines()) <= 8
    from conftest import TOKEN
    import os

    os.environ["GRANFLOW_TOKEN"] = TOKEN
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        scope = {}
        exec(block.replace("http://127.0.0.1:8080", server.url), scope)
    finally:
        os.chdir(cwd)
    assert len(scope["stress"]) > 0 and "p_star_top" in scope["stress"].columns
