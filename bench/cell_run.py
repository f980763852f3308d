"""The simulated robot cell end to end: ``multigrasp cell run --config sim`` through the HTTP
service, every attempt checked in the service's trial store; writes the ``cell_run`` section of
bench/RESULTS.md.

Starts ``multigrasp serve --port PORT`` on a fresh data folder, runs the exact command of issue 17
on held-out plates (the builtin procedural set with a seed used nowhere in development), reads
the trial ids of the summary back from the store (SQLite), and stops the service.

    python bench/cell_run.py --plates 30 --seed 2026

With ``--run CONFIG=POLICY`` (repeatable) it compares cells and plate policies instead, one
row per run, in the ``cell_run_plate_policies`` section:

    python bench/cell_run.py --plates 30 --seed 2026 --run sim --run sim=below-cut \
        --run sim-wrist --run sim-wrist=below-cut --run sim-wrist=look-again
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


def _serve_and_run(args, config: str = "sim", policy: str = "none") -> dict:
    """One ``cell run`` through a fresh service and trial store: the summary ``r``, the
    command, its wall time and what the store holds of it."""
    from multigrasp.trials import TrialStore

    url = f"http://127.0.0.1:{args.port}"
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, MULTIGRASP_DATA_DIR=str(Path(tmp) / "data"))
        server = subprocess.Popen([CLI, "serve", "--port", str(args.port), "--log-level",
                                   "warning"], env=env)  # fmt: skip
        try:
            _wait_ready(url)
            out = Path(tmp) / "out.json"
            cmd = [CLI, "cell", "run", "--config", config, "--objects", args.objects,
                   "--plates", str(args.plates), "--seed", str(args.seed), "--server", url,
                   "--json", str(out), "--quiet"]  # fmt: skip
            if policy != "none":
                cmd += ["--plate-policy", policy]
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
    return dict(r=r, shown=shown, wall=wall, in_store=in_store,
                successes_stored=successes_stored, total=total)  # fmt: skip


def _policies(args) -> None:
    """The ``cell_run_plate_policies`` section: one row per ``--run CONFIG=POLICY``."""
    rows = []
    for spec in args.run:
        config, _, policy = spec.partition("=")
        o = _serve_and_run(args, config, policy or "none")
        r = o["r"]
        rows.append([config, policy or "none", r["objects_total"],
                     f"{r['picked']}/{r['objects_total']}",
                     round(100 * r["completion"], 1), r["cleared_plates"], r["trials"],
                     round(100 * r["success_rate"], 1), r["no_grasp"],
                     f"{r['fallback_successes']}/{r['fallback_trials']}",
                     f"{r['wider_successes']}/{r['wider_trials']}",
                     f"{o['in_store']}/{r['trials']}", round(r["picks_per_hour"]),
                     round(r["plan_ms_median"]), round(o["wall"])])  # fmt: skip
    body = (
        f"`python bench/cell_run.py --plates {args.plates} --seed {args.seed} "
        + " ".join(f"--run {s}" for s in args.run)
        + f"`: per row `multigrasp cell run --config CONFIG --plate-policy POLICY --plates "
        f"{args.plates} --seed {args.seed}` through a fresh service and trial store; "
        f"{time.strftime('%Y-%m-%d')}.\n\n"
        + table(["cell", "plate policy", "objects", "picked", "completion %", "plates cleared",
                 "attempts", "success %", "attempts w/o grasp", "below the cut (ok/trials)",
                 "after a second look (ok/trials)", "attempts in store", "picks/h",
                 "plan ms median", "wall s"], rows)  # fmt: skip
        + "\n\nHeld-out plates (the builtin procedural objects of seed "
        f"{args.seed}, a seed used nowhere in development). `sim` has the fixed overhead "
        "camera; `sim-wrist` the same arm and hand with the camera on the wrist, observing "
        "from the home pose straight down from 0.62 m. Plate policies as "
        "`GraspExecutor(plate_policy=...)` runs them: `below-cut` executes the plan's best "
        "fallback grasp when none passes the cut; `look-again` first moves the wrist camera "
        "over the object the image border cuts (where the arm reaches the pose) and plans "
        "again. Picks per hour as `sim bench` counts them (simulated trial time + 2.24 s per "
        "attempt + planning); on the cell the simulated time already holds the free-space "
        "moves to the drop and home, so the rates are lower than `sim bench`'s: compare rows, "
        "not tables. Wall time on a 2-core machine shared with other jobs.\n"
    )
    write_section(args.section, body)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plates", type=int, default=30)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--objects", default="builtin")
    ap.add_argument("--port", type=int, default=8093)
    ap.add_argument("--run", action="append", default=[], metavar="CONFIG=POLICY",
                    help="compare cells and plate policies (repeatable): one row each, in "
                    "--section instead of cell_run")  # fmt: skip
    ap.add_argument("--section", default="cell_run_plate_policies")
    args = ap.parse_args()
    if args.run:
        _policies(args)
        return
    o = _serve_and_run(args)
    r, wall, shown = o["r"], o["wall"], o["shown"]
    in_store, successes_stored, total = o["in_store"], o["successes_stored"], o["total"]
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
