"""Client, Job and Sweep: the HTTP API of ``granflow serve`` (docs/service.md) in Python."""

from __future__ import annotations

import io
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, Iterator, List, Mapping, Optional, Union
from urllib.parse import quote

import httpx

from .errors import GranflowError
from .events import Done, Event, decode

Spec = Union[Mapping[str, Any], str]

#: statuses after which a job changes no more
FINISHED = ("succeeded", "failed", "canceled")

#: the short names `Job.frame` takes, and their files
FRAMES = {
    "stress": "stress.csv",
    "stress_transducer": "stress_transducer.csv",
    "q6": "q6.csv",
    "profiles": "profiles.csv",
    "profiles_mean": "profiles_mean.csv",
    "energy": "energy.csv",
    "temperature": "temperature.csv",
    "free_times": "free_times.csv",
    "spectrum": "spectrum.csv",
    "stress_pdf": "stress_pdf.csv",
    "wavelet": "wavelet.csv",
    "wavelet_ridge": "wavelet_ridge.csv",
}


@dataclass(frozen=True)
class ResultFile:
    name: str
    bytes: int
    kind: str
    media_type: str


@dataclass(frozen=True)
class Summary:
    """A finished job's ``summary.json``: the fields most read, and all of it in ``raw``."""

    status: str
    error: Optional[Dict[str, Any]]
    collisions: int
    events: int
    t: float
    t_star: Optional[float]
    wall_seconds: float
    collisions_per_second: float
    raw: Dict[str, Any]

    @classmethod
    def from_json(cls, body: Dict[str, Any]) -> "Summary":
        return cls(
            status=body.get("status", ""),
            error=body.get("error"),
            collisions=int(body.get("collisions", 0)),
            events=int(body.get("events", 0)),
            t=float(body.get("t", 0.0)),
            t_star=body.get("t_star"),
            wall_seconds=float(body.get("wall_seconds", 0.0)),
            collisions_per_second=float(body.get("collisions_per_second", 0.0)),
            raw=body,
        )


class Client:
    """A granflow service at ``url`` (``http://host:port``), with its bearer token if it wants one."""

    def __init__(self, url: str, token: Optional[str] = None, timeout: float = 30.0):
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self._http = httpx.Client(base_url=url.rstrip("/"), headers=headers, timeout=timeout)

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    # -- requests ---------------------------------------------------------------

    def _request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        try:
            response = self._http.request(method, path, **kwargs)
        except httpx.HTTPError as e:
            raise GranflowError(code="unreachable", message=f"{method} {path}: {e}") from e
        if response.is_error:
            try:
                body = response.json()
            except ValueError:
                body = None
            raise GranflowError.from_answer(response.status_code, body, response.text)
        return response

    def _json(self, method: str, path: str, **kwargs: Any) -> Any:
        response = self._request(method, path, **kwargs)
        try:
            return response.json()
        except ValueError as e:
            raise GranflowError(code="malformed", message=f"{method} {path}: the answer is not JSON ({e})") from e

    # -- jobs -------------------------------------------------------------------

    def validate(self, spec: Spec) -> Dict[str, Any]:
        """The derived scene of a spec, or a GranflowError naming every bad field."""
        return self._json("POST", "/v1/jobs:validate", content=_text(spec))

    def submit(self, spec: Spec, idempotency_key: Optional[str] = None) -> "Job":
        """Queues a job; the same key again returns the same job instead of a second one."""
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else {}
        record = self._json("POST", "/v1/jobs", content=_text(spec), headers=headers)
        return Job(self, record)

    def job(self, job_id: str) -> "Job":
        return Job(self, self._json("GET", f"/v1/jobs/{job_id}"))

    def jobs(self, status: Union[str, Iterable[str], None] = None, page_size: int = 50) -> Iterator["Job"]:
        """Every job (or those of the given statuses), newest first, fetched a page at a time."""
        params: Dict[str, Any] = {"limit": page_size}
        if status is not None:
            params["status"] = status if isinstance(status, str) else ",".join(status)
        while True:
            page = self._json("GET", "/v1/jobs", params=params)
            for record in page["results"]:
                yield Job(self, record)
            if not page.get("next"):
                return
            params["after"] = page["next"]

    # -- sweeps -----------------------------------------------------------------

    def sweep(self, base: Spec, axes: Mapping[str, Any]) -> "Sweep":
        """One job per point of the axes' product (see docs/service.md for the axes)."""
        base_value = json.loads(base) if isinstance(base, str) else dict(base)
        record = self._json("POST", "/v1/sweeps", content=json.dumps({"base": base_value, "axes": dict(axes)}))
        return Sweep(self, record)

    def get_sweep(self, sweep_id: str) -> "Sweep":
        return Sweep(self, self._json("GET", f"/v1/sweeps/{sweep_id}"))

    # -- studies (run with `granflow study … --store` on a shared store) --------

    def studies(self) -> List[Dict[str, Any]]:
        """Every study with a job on this server's store: name, cases, counts by status."""
        return self._json("GET", "/v1/studies")["results"]

    def study(self, name: str) -> Dict[str, Any]:
        """A study's cases by status and each case's latest job (``jobs``: case, job,
        status, fraction, error); ``name`` is the study's, ``-quick`` after it for --quick."""
        return self._json("GET", f"/v1/studies/{name}")


class Job:
    """A job of the service; ``record`` is its last fetched state."""

    def __init__(self, client: Client, record: Dict[str, Any]):
        self._client = client
        self.id: str = record["id"]
        self.record = record

    def __repr__(self) -> str:
        return f"Job({self.id!r}, {self.record.get('status')!r})"

    def refresh(self) -> Dict[str, Any]:
        self.record = self._client._json("GET", f"/v1/jobs/{self.id}")
        return self.record

    def status(self) -> str:
        return self.refresh()["status"]

    def wait(self, timeout: Optional[float] = None, poll: float = 0.25) -> str:
        """Waits until the job has finished and returns its status; TimeoutError after ``timeout`` s."""
        return _poll(self.status, lambda status: status in FINISHED, timeout, poll, f"job {self.id}")

    def cancel(self) -> str:
        self.record = self._client._json("POST", f"/v1/jobs/{self.id}/cancel")
        return self.record["status"]

    def stream(self, after: int = 0, retries: int = 5, retry_delay: float = 0.5) -> Iterator[Event]:
        """The job's events, replayed from the start (or after event ``after``), then live,
        until ``Done``. A dropped connection is resumed where it broke (Last-Event-ID):
        no event is lost or repeated. When ``retries`` reconnections in a row bring
        nothing new, it raises GranflowError. A job its server put back on the queue
        (a stop, a crash) runs again from its start: the stream then carries
        ``Status("queued", reason=…)`` and the new attempt's rows from t* = 0, so drop
        what you gathered from the attempt before."""
        last, failures = after, 0
        while True:
            got_any = False
            try:
                for event in self._events_after(last):
                    got_any = True
                    last = event.id
                    yield event
                    if isinstance(event, Done):
                        return
                # the server closed the stream before `done`: resume
            except GranflowError as e:
                if e.code != "unreachable":
                    raise
            failures = 0 if got_any else failures + 1
            if failures > retries:
                raise GranflowError(code="unreachable", message=f"the stream of {self.id} broke {failures} times")
            time.sleep(retry_delay * failures)

    def _events_after(self, last: int) -> Iterator[Event]:
        http = self._client._http
        headers = {"Last-Event-ID": str(last), "Accept": "text/event-stream"}
        try:
            with http.stream("GET", f"/v1/jobs/{self.id}/events", headers=headers, timeout=httpx.Timeout(60.0)) as r:
                if r.is_error:
                    r.read()
                    try:
                        body = r.json()
                    except ValueError:
                        body = None
                    raise GranflowError.from_answer(r.status_code, body, r.text)
                yield from _sse(r.iter_lines())
        except ValueError as e:
            raise GranflowError(code="malformed", message=f"the stream of {self.id}: {e}") from e
        except httpx.HTTPError as e:
            raise GranflowError(code="unreachable", message=f"the stream of {self.id}: {e}") from e

    def files(self) -> List[ResultFile]:
        body = self._client._json("GET", f"/v1/jobs/{self.id}/files")
        return [ResultFile(f["name"], int(f["bytes"]), f["kind"], f["media_type"]) for f in body["files"]]

    def content(self, name: str) -> bytes:
        """One result file's bytes."""
        return self._client._request("GET", f"/v1/jobs/{self.id}/results/{quote(name, safe='')}").content

    def download(self, name: str, directory: Union[str, Path] = ".") -> Path:
        """Writes one result file into ``directory`` (under its own name, never a path
        elsewhere) and returns its path."""
        path = Path(directory) / Path(name).name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(self.content(name))
        return path

    def frame(self, name: str):
        """A result table as a pandas DataFrame: ``stress``, ``q6``, ``profiles``, ... (FRAMES)
        or a file name of ``files()`` ending in .csv or .parquet."""
        import pandas as pd

        file = FRAMES.get(name, name)
        if not file.endswith((".csv", ".parquet")):
            tables = ", ".join(FRAMES)
            raise GranflowError(code="invalid", message=f"{name!r} is no table: one of {tables}, or a .csv or .parquet file")
        data = io.BytesIO(self.content(file))
        return pd.read_parquet(data) if file.endswith(".parquet") else pd.read_csv(data, **_exact())

    def summary(self) -> Summary:
        return Summary.from_json(self._client._json("GET", f"/v1/jobs/{self.id}/results"))


class Sweep:
    """A sweep of the service; ``record`` is its last fetched state."""

    def __init__(self, client: Client, record: Dict[str, Any]):
        self._client = client
        self.id: str = record["id"]
        self.record = record

    def __repr__(self) -> str:
        return f"Sweep({self.id!r})"

    def status(self) -> Dict[str, Any]:
        """Its points by status, the fraction done, whether it has finished."""
        self.record = self._client._json("GET", f"/v1/sweeps/{self.id}")
        return self.record

    def wait(self, timeout: Optional[float] = None, poll: float = 0.5) -> Dict[str, Any]:
        return _poll(self.status, lambda record: record.get("finished"), timeout, poll, f"sweep {self.id}")

    def cancel(self) -> Dict[str, Any]:
        self.record = self._client._json("POST", f"/v1/sweeps/{self.id}/cancel")
        return self.record

    def table(self, columns: Optional[Iterable[str]] = None):
        """One row per point as a DataFrame: the axes' values and the named summary fields."""
        import pandas as pd

        params = {"format": "csv"}
        if columns is not None:
            params["columns"] = ",".join(columns)
        text = self._client._request("GET", f"/v1/sweeps/{self.id}/table", params=params).text
        return pd.read_csv(io.StringIO(text), **_exact())


def _poll(fetch, done, timeout: Optional[float], poll: float, what: str):
    """Fetches until `done` holds for the answer, which it returns; TimeoutError after `timeout` s."""
    deadline = None if timeout is None else time.monotonic() + timeout
    while not done(answer := fetch()):
        if deadline is not None and time.monotonic() >= deadline:
            raise TimeoutError(f"{what} has not finished after {timeout} s")
        time.sleep(poll)
    return answer


def _exact() -> Dict[str, str]:
    """read_csv's options that give every number as the file wrote it, to the bit
    (pandas 3 does by default and deprecates the option)."""
    import pandas as pd

    return {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def _text(spec: Spec) -> str:
    return spec if isinstance(spec, str) else json.dumps(spec)


def _sse(lines: Iterable[str]) -> Iterator[Event]:
    """Server-sent events from their lines (the id, event and data fields; comments skipped)."""
    seq, kind, data = None, "message", []
    for line in lines:
        if line == "":
            if data and seq is not None:
                yield decode(int(seq), kind, "\n".join(data))
            seq, kind, data = None, "message", []
        elif line.startswith(":"):
            continue
        else:
            name, _, value = line.partition(":")
            value = value[1:] if value.startswith(" ") else value
            if name == "id":
                seq = value
            elif name == "event":
                kind = value
            elif name == "data":
                data.append(value)
