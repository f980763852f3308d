"""Closed-loop grasp success in simulation: the exploration policy vs. the two-finger baseline.

Runs ``multigrasp sim bench`` (plate clearing in MuJoCo, planner in-process) for each policy on
the same builtin mixed plates and writes the ``sim_success`` section of bench/RESULTS.md.
Usage: python bench/sim_success.py [--scenes 12] [--seed 0] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import table, write_section  # noqa: E402

POLICIES = ("explore", "model", "two-finger")


def run(policy: str, scenes: int, seed: int, workers: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.json"
        cmd = [sys.executable, "-m", "multigrasp.service.cli", "sim", "bench", "--policy", policy,
               "--scenes", str(scenes), "--seed", str(seed), "--workers", str(workers),
               "--json", str(out)]  # fmt: skip
        subprocess.run(cmd, check=True)
        return json.loads(out.read_text())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    res = [run(p, args.scenes, args.seed, args.workers) for p in POLICIES]
    rows = [
        [r["policy"], r["hand"], r["ranking"], r["trials"], r["successes"],
         100.0 * r["success_rate"], f"{r['picked']}/{r['objects_total']}", r["no_grasp"],
         r["picks_per_hour"], r["plan_ms_median"], f"{r['trials_per_s_per_worker']:.2f}"]
        for r in res
    ]  # fmt: skip
    head = [
        "policy", "hand", "ranking", "trials", "successes", "success %", "picked/objects",
        "attempts w/o grasp", "picks/h (sim)", "plan ms median", "trials/s per worker",
    ]  # fmt: skip
    cats = sorted({c for r in res for c in r["per_category"]})
    cat_rows = [
        [c] + [
            f"{100 * r['per_category'][c]['success_rate']:.0f} % "
            f"({r['per_category'][c]['successes']}/{r['per_category'][c]['trials']})"
            if c in r["per_category"] else "–"
            for r in res
        ]
        for c in cats
    ]  # fmt: skip
    outcomes = "; ".join(
        f"{r['policy']}: " + ", ".join(f"{k} {v}" for k, v in r["reasons"].items()) for r in res
    )
    body = "\n\n".join(
        [
            table(head, rows),
            table(["category (target object)", *POLICIES], cat_rows),
            f"{args.scenes} plates (seed {args.seed}, 1–12 builtin objects each, all six "
            "categories), cleared until empty or 3 failures in a row; both policies see the same "
            "plates. Success = executed trials that lift the object 0.2 m and keep it through a "
            "1 s shaken hold. Picks/h count simulated trial time plus 2.24 s per attempt of "
            "unsimulated arm motion (the paper's grasp-and-place); planning is not added. "
            f"Trials/s per worker is wall clock over {args.workers} worker processes, including "
            f"rendering, planning, physics and settling. Outcomes — {outcomes}.",
        ]
    )
    write_section("sim_success", body)


if __name__ == "__main__":
    main()
