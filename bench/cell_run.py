"""The simulated robot cell end to end: ``multigrasp cell run --config sim`` through the HTTP
service, every attempt checked in the service's trial store; writes the ``cell_run`` section of
bench/RESULTS.md.

Starts ``multigrasp serve --port PORT`` on a fresh data folder, runs the exact command of issue 17
on held-out plates (the builtin procedural set with a seed used nowhere in development), reads
the trial ids of the summary back from the store (SQLite), and stops the service.

    python bench/cell_run.py --plates 30 --seed 2026
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

from _results import table, write_section

ROOT = Path(__file__).resolve().parent.parent
CLI = str(Path(sys.executable).parent / "multigrasp")


def _wait_ready(url: str, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            with urllib.request.urlopen(url + "/readyz", timeout=2) as r:
                if json.load(r).get("ready"):
                    return
        except OSError:
            pass
        time.sleep(1.0)
    raise RuntimeError(f"the service at {url} did not become ready")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plates", type=int, default=30)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--objects", default="builtin")
    ap.add_argument("--port", type=int, default=8093)
    args = ap.parse_args()

    from multigrasp.trials import TrialStore

    url = f"http://127.0.0.1:{args.port}"
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, MULTIGRASP_DATA_DIR=str(Path(tmp) / "data"))
        server = subprocess.Popen([CLI, "serve", "--port", str(args.port), "--log-level",
                                   "warning"], env=env)  # fmt: skip
        try:
            _wait_ready(url)
            out = Path(tmp) / "out.json"
            cmd = [CLI, "cell", "run", "--config", "sim", "--objects", args.objects, "--plates",
                   str(args.plates), "--seed", str(args.seed), "--server", url, "--json",
                   str(out), "--quiet"]  # fmt: skip
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, cwd=ROOT)
            wall = time.perf_counter() - t0
            r = json.loads(out.read_text())
        finally:
            server.terminate()
            server.wait(timeout=30)
        with TrialStore(Path(tmp) / "data" / "trials.sqlite") as store:
            stored = [store.get(t) for t in r["trial_ids"]]
            in_store = sum(t is not None for t in stored)
            successes_stored = sum(t.success for t in stored if t is not None)
            total = store.count()  # nothing else was stored during the run
    shown = " ".join(c if " " not in c else repr(c) for c in cmd[1:])
    shown = shown.replace(str(out), "out.json").replace("--quiet", "").strip()
    rows = [[r["scenes"], r["objects_total"], r["trials"], r["successes"],
             round(100 * r["success_rate"], 1), f"{r['picked']}/{r['objects_total']}",
             r["no_grasp"], f"{in_store}/{r['trials']}", successes_stored,
             round(100 * (r["judge_agreement"] or 0.0), 1), round(r["plan_ms_median"]),
             round(wall)]]  # fmt: skip
    cats = [[k, v["trials"], v["successes"], round(100 * v["success_rate"], 1)]
            for k, v in r["per_category"].items()]  # fmt: skip
    body = (
        f"`multigrasp {shown}` (issue 17), the service on port {args.port} with a fresh trial "
        f"store; {time.strftime('%Y-%m-%d')}.\n\n"
        + table(
            [
                "plates",
                "objects",
                "attempts",
                "successes",
                "success %",
                "picked",
                "attempts w/o grasp",
                "attempts in store",
                "stored successes",
                "judge agrees %",
                "plan ms median",
                "wall s",
            ],
            rows,
        )  # fmt: skip
        + "\n\n"
        + table(["category (target)", "attempts", "successes", "success %"], cats)
        + f"\n\nOutcomes: {', '.join(f'{k} {v}' for k, v in r['reasons'].items())}. "
        "Held-out plates: the builtin procedural objects of seed "
        f"{args.seed}, a seed used nowhere in development (which used seed 101); no YCB, GSO "
        "or random_urdfs objects. Every attempt is one `GraspExecutor.pick` through the HTTP "
        "service: capture from the cell's fixed overhead camera, plan (top 5, 512 seeds), the "
        "workspace, table-clearance and UR5 IK checks, then physics throughout: free-space "
        "moves from home, approach, close with the force limit, the hand-feedback judge, lift "
        "0.2 m, carry to the drop pose off the table, release. Success = the lifted object "
        "landed off the table at the drop (the simulator's truth, the stored label); "
        "'judge agrees' = how often the hand-feedback verdict matched it. Attempts in store: "
        "the summary's trial ids read back from the service's SQLite store "
        f"({in_store} found, {total} trials in the store in all; their stored labels sum to "
        f"{successes_stored} successes). "
        "Not executed (no collision-free grasp scored above the planner's threshold): "
        f"{r['no_grasp']} attempts ({r.get('not_executed', {})}). Wall time on a 2-core "
        "machine shared with other jobs.\n"
    )
    write_section("cell_run", body)


if __name__ == "__main__":
    main()
