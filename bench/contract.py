"""The API contract check: schemathesis ``--checks all`` against the live service.

Starts ``multigrasp serve`` twice (without and with ``MULTIGRASP_API_TOKEN``) and runs the
schemathesis CLI against each one's ``/openapi.json`` from the repository root (so the committed
``schemathesis.toml`` applies), the token run with ``Authorization: Bearer``. A run passes when
schemathesis reports no failure. Writes its section of bench/RESULTS.md with ``--write``.
Usage: python bench/contract.py [--max-examples 100] [--seed 1] [--write]
The test suite (tests/test_contract.py) runs the same at a small example count.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

TOKEN = "contract-check-token"


def schemathesis_cmd() -> list[str]:
    exe = Path(sys.executable).parent / "schemathesis"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "schemathesis.cli"]


def run_contract(
    token: bool, max_examples: int, seed: int, phases: str | None = None, workers: int = 1
) -> dict:
    """One service, one schemathesis run; returns passed, counts, seconds and the output."""
    from multigrasp.service.process import ServerProcess

    env = {
        "MULTIGRASP_PRELOAD_HANDS": '["inspire", "parallel_jaw"]',
        "MULTIGRASP_POOL_SIZE": "2",
        "MULTIGRASP_QUEUE_SIZE": "8",
        "MULTIGRASP_LOG_LEVEL": "warning",
    }
    if token:
        env["MULTIGRASP_API_TOKEN"] = TOKEN
    with tempfile.TemporaryDirectory(prefix="mg-contract-") as tmp:
        with ServerProcess(Path(tmp) / "data", env=env, log_path=Path(tmp) / "server.log") as srv:
            cmd = schemathesis_cmd() + [
                "run",
                f"{srv.url}/openapi.json",
                "--checks",
                "all",
                "--max-examples",
                str(max_examples),
                "--seed",
                str(seed),
                "--workers",
                str(workers),
                "--request-timeout",
                "60",
                "--no-color",
            ]
            if phases:
                cmd += ["--phases", phases]
            if token:
                cmd += ["-H", f"Authorization: Bearer {TOKEN}"]
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=3600)
            seconds = time.perf_counter() - t0
            server_log = srv.log_tail(4000)
    out = proc.stdout + proc.stderr
    generated = re.search(r"(\d+) generated", out)
    failures = re.search(r"(\d+) failures?", out.split("SUMMARY")[-1])
    return {
        "token": token,
        "passed": proc.returncode == 0,
        "returncode": proc.returncode,
        "generated": int(generated.group(1)) if generated else 0,
        "failures": int(failures.group(1)) if failures else 0,
        "seconds": seconds,
        "output": out,
        "server_log": server_log,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-examples", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--write", action="store_true", help="write the bench/RESULTS.md section")
    args = ap.parse_args()
    from _results import table, write_section

    rows, ok = [], True
    for token in (False, True):
        r = run_contract(token, args.max_examples, args.seed)
        ok &= r["passed"]
        print(r["output"][-3000:])
        rows.append(
            [
                "with token" if token else "no token",
                r["generated"],
                r["failures"],
                "pass" if r["passed"] else f"FAIL (exit {r['returncode']})",
                f"{r['seconds']:.0f}",
            ]
        )
    body = (
        f"schemathesis `--checks all`, `--max-examples {args.max_examples}`, "
        f"`--seed {args.seed}`, all phases (examples, coverage, fuzzing, stateful), against "
        "`multigrasp serve` started without and with `MULTIGRASP_API_TOKEN`; the config is the "
        "committed schemathesis.toml. Timings on a shared 2-core machine.\n\n"
        + table(["service", "test cases", "failures", "result", "seconds"], rows)
    )
    if args.write:
        write_section("API contract (schemathesis)", body)
    else:
        print(body)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
