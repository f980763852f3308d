"""`multigrasp healthcheck`: exit 0 when the local service answers ``GET /readyz`` with 200.

The container's HEALTHCHECK runs it (no curl in the image). It reads the port from
``MULTIGRASP_PORT`` like the server, asks 127.0.0.1, and needs no token (``/readyz`` is open).
"""

from __future__ import annotations

import argparse
import os
import sys
import urllib.error
import urllib.request

HELP = "exit 0 when the local service is ready (GET /readyz)"


def register(sub) -> None:
    _arguments(sub.add_parser("healthcheck", help=HELP)).set_defaults(func=_cmd_healthcheck)


def main(argv: list[str]) -> int:
    """``multigrasp healthcheck ARGS`` without the rest of the CLI: building the full parser
    imports torch (the training flags come from its config), seconds a HEALTHCHECK with a
    5 s timeout cannot spare on a loaded host."""
    parser = argparse.ArgumentParser(prog="multigrasp healthcheck", description=HELP)
    return _cmd_healthcheck(_arguments(parser).parse_args(argv))


def _arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--url", default=None, help="default http://127.0.0.1:$MULTIGRASP_PORT/readyz")
    p.add_argument("--timeout", type=float, default=4.0, help="seconds")
    return p


def _cmd_healthcheck(args) -> int:
    url = args.url or f"http://127.0.0.1:{os.environ.get('MULTIGRASP_PORT', '8080')}/readyz"
    try:
        with urllib.request.urlopen(url, timeout=args.timeout) as r:
            ok = r.status == 200
    except (urllib.error.URLError, OSError) as exc:
        print(f"not ready: {exc}", file=sys.stderr)
        return 1
    return 0 if ok else 1
