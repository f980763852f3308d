"""`multigrasp healthcheck`, the container's probe: its verdict, and that it stays light."""

from __future__ import annotations

import http.server
import subprocess
import sys
import threading

from multigrasp.cli import main
from tests.live import free_port


class _Ready(http.server.BaseHTTPRequestHandler):
    status = 200

    def do_GET(self):  # noqa: N802 - the stdlib's name
        self.send_response(self.status if self.path == "/readyz" else 404)
        self.end_headers()

    def log_message(self, *args):
        pass


def _serve(status: int) -> tuple[http.server.HTTPServer, str]:
    handler = type("Handler", (_Ready,), {"status": status})
    srv = http.server.HTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    return srv, f"http://127.0.0.1:{srv.server_port}/readyz"


def test_ready_not_ready_and_down():
    for status, code in ((200, 0), (503, 1)):
        srv, url = _serve(status)
        try:
            assert main(["healthcheck", "--url", url, "--timeout", "5"]) == code
        finally:
            srv.shutdown()
    assert main(["healthcheck", "--url", f"http://127.0.0.1:{free_port()}/readyz"]) == 1


def test_the_probe_imports_no_torch():
    # HEALTHCHECK gives it 5 s: torch, Open3D and numba alone take longer on a loaded host
    probe = (
        "import sys; from multigrasp.cli import main; "
        "main(['healthcheck', '--url', 'http://127.0.0.1:9/readyz', '--timeout', '0.5']); "
        "heavy = {'torch', 'open3d', 'numba'} & set(sys.modules); "
        "assert not heavy, heavy"
    )
    subprocess.run([sys.executable, "-c", probe], check=True, timeout=60)
