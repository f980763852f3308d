"""`multigrasp healthcheck`: exit 0 when the local service answers ``GET /readyz`` with 200.

The container's HEALTHCHECK runs it (no curl in the image). It reads the port from
``MULTIGRASP_PORT`` like the server, asks 127.0.0.1, and needs no token (``/readyz`` is open).
"""

from __future__ import annotations

import os
import sys
import urllib.error
import urllib.request


def register(sub) -> None:
    p = sub.add_parser("healthcheck", help="exit 0 when the local service is ready (GET /readyz)")
    p.add_argument("--url", default=None, help="default http://127.0.0.1:$MULTIGRASP_PORT/readyz")
    p.add_argument("--timeout", type=float, default=4.0, help="seconds")
    p.set_defaults(func=_cmd_healthcheck)


def _cmd_healthcheck(args) -> int:
    url = args.url or f"http://127.0.0.1:{os.environ.get('MULTIGRASP_PORT', '8080')}/readyz"
    try:
        with urllib.request.urlopen(url, timeout=args.timeout) as r:
            ok = r.status == 200
    except (urllib.error.URLError, OSError) as exc:
        print(f"not ready: {exc}", file=sys.stderr)
        return 1
    return 0 if ok else 1
