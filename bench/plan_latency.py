"""Planning latency per stage vs. cloud size and candidate count.

Scenes are synthetic clutter (sim.scenes) rendered by the overhead D415-like camera at full
640×480 (~300k points); the 20k and 100k rows are random subsets of the same clouds. Rows ask
for the default top_k 10; the last asks for 100, which the first collision pass cannot fill,
so the second pass over the seeds' next cells runs (its candidates count as checked).
Total CPU is the process's CPU time over the plan (all threads): on a shared machine the
wall time waits for cores that others hold, the CPU time much less. The load average at the
start and the end is printed under the table.
Usage: python bench/plan_latency.py [--scenes 3] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import full_resolution, peak_rss_mb, table, write_section  # noqa: E402

from multigrasp.planning.planner import Planner  # noqa: E402
from multigrasp.sim.scenes import make_scene  # noqa: E402

#: the pipeline's own stage names (planning.pipeline.exploit_stages), in order
STAGES = [
    "preprocess",
    "seeds",
    "representation",
    "decision",
    "ranking",
    "candidates",
    "collision",
    "verification",
    "second_pass",
    "contacts",
]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    clouds = []
    for s in range(args.scenes):
        scene = full_resolution(make_scene(seed=100 + s, num_objects=5))
        clouds.append(scene.render(np.random.default_rng(s)))
    planner = Planner()
    planner.plan(clouds[0].points, seed=0)  # warm-up: imports, thread pools, caches
    load_start = os.getloadavg()[0]
    rows = []
    cases = [(n, c, 10) for n in (20_000, 100_000, 300_000) for c in (100, 500, 2000)]
    for n_points, n_cand, top_k in [*cases, (300_000, 500, 100)]:
        samples: dict[str, list[float]] = {k: [] for k in STAGES + ["total", "cpu"]}
        n_grasps, n_checked = [], []
        for i, sc in enumerate(clouds):
            rng = np.random.default_rng(i)
            pts = sc.points
            if n_points < len(pts):
                pts = pts[rng.choice(len(pts), n_points, replace=False)]
            # One cell per grasp point by default; more per point when the budget exceeds
            # the points, so a 2000-candidate row really checks 2000 candidates.
            per_seed = max(1, -(-2 * n_cand // 1024))
            for r in range(args.repeats):
                t0, c0 = time.perf_counter(), time.process_time()
                res = planner.plan(
                    pts, max_candidates=n_cand, candidates_per_seed=per_seed, seed=r,
                    top_k=top_k,
                )  # fmt: skip
                wall = (time.perf_counter() - t0) * 1000
                samples["cpu"].append((time.process_time() - c0) * 1000)
                for k in STAGES:
                    samples[k].append(res.timing_ms.get(k, 0.0))
                samples["total"].append(wall)
                n_grasps.append(len(res.grasps))
                n_checked.append(res.num_candidates)
        med = {k: float(np.median(v)) for k, v in samples.items()}
        p90 = float(np.percentile(samples["total"], 90))
        rows.append(
            [f"{n_points // 1000}k", top_k, f"{n_cand} ({np.mean(n_checked):.0f})"]
            + [med[k] for k in STAGES]
            + [med["total"], p90, med["cpu"], float(np.mean(n_grasps))]
        )
        print(rows[-1], flush=True)
    header = ["points", "top_k", "candidates (checked)"] + [f"{k} ms" for k in STAGES]
    header += ["total median ms", "total p90 ms", "total CPU ms", "grasps returned"]
    body = table(header, rows)
    body += (
        f"\n\nMedians over {args.scenes} scenes × {args.repeats} runs (stage medians are "
        f"per stage, so they need not add up to the total). Peak RSS of the whole "
        f"benchmark process: {peak_rss_mb():.0f} MiB. Load average (1 min) at the start "
        f"{load_start:.1f}, at the end {os.getloadavg()[0]:.1f}, on {os.cpu_count()} cores."
    )
    write_section("plan_latency", body)


if __name__ == "__main__":
    main()
