"""`multigrasp serve` as a child process on a free local port (tests, benches, the contract run).

:class:`ServerProcess` starts the real server (uvicorn, the same entry point as production) with
``MULTIGRASP_*`` settings in its environment, waits until ``/readyz`` answers 200, and stops it
with SIGTERM (graceful: in-flight requests finish) or SIGKILL (a crash).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServerProcess:
    """One ``multigrasp serve`` child. ``env``: extra ``MULTIGRASP_*`` (or other) variables."""

    def __init__(
        self,
        data_dir: str | Path,
        env: dict[str, str] | None = None,
        log_path: str | Path | None = None,
        ready_timeout_s: float = 180.0,
    ):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.data_dir = Path(data_dir)
        self.log_path = Path(log_path) if log_path else self.data_dir / "server.log"
        self.env = {
            **os.environ,
            "MULTIGRASP_HOST": "127.0.0.1",
            "MULTIGRASP_PORT": str(self.port),
            "MULTIGRASP_DATA_DIR": str(self.data_dir),
            **(env or {}),
        }
        self.ready_timeout_s = ready_timeout_s
        self.proc: subprocess.Popen | None = None

    def start(self) -> ServerProcess:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "ab")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "multigrasp.cli", "serve"],
            env=self.env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + self.ready_timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the server exited ({self.proc.returncode}): {self.log_tail()}")
            if self.ready():
                return self
            time.sleep(0.2)
        self.kill()
        raise RuntimeError(
            f"the server was not ready in {self.ready_timeout_s} s: {self.log_tail()}"
        )

    def ready(self) -> bool:
        try:
            with urllib.request.urlopen(f"{self.url}/readyz", timeout=2) as r:
                return r.status == 200
        except (urllib.error.URLError, OSError):
            return False

    def log_tail(self, n: int = 2000) -> str:
        try:
            return self.log_path.read_text(errors="replace")[-n:]
        except OSError:
            return ""

    def stop(self, timeout_s: float = 30.0) -> int:
        """SIGTERM and wait; returns the exit code (SIGKILL after ``timeout_s``)."""
        if self.proc is None or self.proc.poll() is not None:
            return self._close()
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        return self._close()

    def kill(self) -> int:
        """SIGKILL: the process dies at once, as in a crash or an OOM kill."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        return self._close()

    def _close(self) -> int:
        if getattr(self, "_log", None) is not None:
            self._log.close()
            self._log = None
        return self.proc.returncode if self.proc is not None else 0

    def __enter__(self) -> ServerProcess:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
