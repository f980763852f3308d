"""Simulator throughput of data collection (issue 4): trials/s with rendering, planning and
physics, per core, where the worker time goes, and the time a 5000-trial collection takes.

Runs ``multigrasp sim collect`` (the library call, exploration policy, builtin objects) into a
temporary store on plates of ``--seed`` (not a shipped data set's seed), ``--trials`` trials
with ``--workers`` processes. The wall clock includes starting the workers (spawn, imports,
planner), as a user's run does. Writes the ``sim_throughput`` section of bench/RESULTS.md.

Usage: python bench/sim_throughput.py [--trials 1000] [--seed 5] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import table, write_section  # noqa: E402

from multigrasp.sim.collect import collect  # noqa: E402

STAGES = {
    "render": "depth rendering (Open3D raycast, noise)",
    "plan": "planning (preprocess, representation, ranking, collision)",
    "trial": "grasp trial physics (approach, close, lift, shaken hold)",
    "other": "scene generation, MuJoCo model build, settling",
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        stats = collect(
            str(Path(tmp) / "trials.db"), args.trials, seed=args.seed, workers=args.workers,
            progress=False,
        )  # fmt: skip
    rate = stats.trials_per_s
    head = table(
        ["trials", "workers", "wall s", "trials/s", "trials/s per core", "5000 trials (min)",
         "explore success %"],
        [[stats.seen, args.workers, stats.wall_s, f"{rate:.2f}", f"{rate / args.workers:.2f}",
          5000 / rate / 60, 100.0 * stats.successes / max(stats.seen, 1)]],
    )  # fmt: skip
    total = sum(stats.stage_s.values())
    stages = table(
        ["stage", "worker s", "share %", "ms per trial"],
        [[f"{k}: {STAGES[k]}", v, 100.0 * v / total, 1e3 * v / max(stats.seen, 1)]
         for k, v in stats.stage_s.items()],
    )  # fmt: skip
    note = (
        f"Exploration policy on builtin plates of seed {args.seed}, "
        f"{stats.plates_cleared} plates. Wall clock includes starting the worker processes. "
        "Worker seconds are summed over the cleared plates of all workers (their sum over "
        "the wall clock is the cores' utilisation)."
    )
    write_section("sim_throughput", f"{head}\n\n{stages}\n\n{note}")


if __name__ == "__main__":
    main()
