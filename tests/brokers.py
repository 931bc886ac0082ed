"""The embedded broker for tests, in a process of its own: amqtt leaves sockets and tasks to the
garbage collector on shutdown, which must not turn into warnings inside the test process."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from troublemaker.services import free_port, port_open

ROOT = Path(__file__).resolve().parent.parent


class BrokerProcess:
    def __init__(
        self, port: int | None = None, *, config: dict | None = None, workdir: Path | None = None
    ) -> None:
        self.port = port or free_port()
        self.config = config
        self.workdir = workdir
        self.process: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"mqtt://127.0.0.1:{self.port}"

    def start(self) -> BrokerProcess:
        args = [sys.executable, "-m", "troublemaker.cli", "broker", "--port", str(self.port)]
        if self.config is not None:
            assert self.workdir is not None, "a configured broker needs a workdir"
            path = self.workdir / f"amqtt-{self.port}.json"
            path.write_text(json.dumps(self.config))
            args += ["--config", str(path)]
        self.process = subprocess.Popen(
            args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        deadline = time.monotonic() + 20
        while not port_open("127.0.0.1", self.port):
            if self.process.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"the embedded broker did not start on port {self.port}")
            time.sleep(0.05)
        return self

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.process = None
