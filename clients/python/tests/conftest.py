"""A real `granflow serve` for the client's tests: port 0, a token, its own data folder.

GRANFLOW_BIN names the binary (tests/python_client.rs passes the one cargo built);
without it, `granflow` on PATH.
"""

import os
import re
import shutil
import subprocess
import threading

import pytest

TOKEN = "client-test-token"


class Server:
    def __init__(self, tmp):
        binary = os.environ.get("GRANFLOW_BIN") or shutil.which("granflow")
        if not binary:
            pytest.fail("no granflow binary: set GRANFLOW_BIN")
        env = dict(os.environ, GRANFLOW_TOKEN=TOKEN, RUST_LOG="warn")
        self.process = subprocess.Popen(
            [binary, "serve", "--http", "127.0.0.1:0", "--grpc", "127.0.0.1:0", "--data", str(tmp), "--workers", "2"],
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        self.lines = []
        ready = threading.Event()

        def read():
            for line in self.process.stderr:
                self.lines.append(line)
                if "serving HTTP on" in line:
                    self.url = re.search(r"http://[0-9.:]+", line).group(0)
                    ready.set()
            ready.set()

        threading.Thread(target=read, daemon=True).start()
        if not ready.wait(30) or not hasattr(self, "url"):
            self.stop()
            pytest.fail("granflow serve did not start: " + "".join(self.lines))

    def stop(self):
        self.process.terminate()
        try:
            self.process.wait(20)
        except subprocess.TimeoutExpired:
            self.process.kill()


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("store"))
    yield s
    s.stop()


@pytest.fixture()
def client(server):
    from granflow_client import Client

    with Client(server.url, token=TOKEN) as c:
        yield c
