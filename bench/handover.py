"""Dynamic grasping: the tracker's update cost, and simulated hand-overs by three methods.

1. Budget: on synthetic clutter rendered by the simulator's camera (~100k points), a full plan
   vs. a track update, in-process (``Tracker.update``) and through the HTTP route with the
   cloud as ``points_b64`` (in-process ASGI client: the SDK's encoding, decoding, update and
   response).
2. Hand-over (``sim.handover``) on the builtin categories, one object per trial in turn:
   representation-similarity tracking, nearest pose between adjacent frames, re-planning every
   frame without association; success, tracking error, lost frames, update latency.

The machine is shared: the load average is reported with the timings.
Usage: python bench/handover.py [--trials 12] [--seed 1000] [--budget-frames 20]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import table, write_section  # noqa: E402

from multigrasp.planning.planner import Planner  # noqa: E402
from multigrasp.planning.tracker import Tracker  # noqa: E402
from multigrasp.sim.handover import (  # noqa: E402
    METHODS,
    ORACLE,
    handover_objects,
    run_handover,
    summarize,
)
from multigrasp.sim.scenes import make_scene  # noqa: E402


def _load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def budget(frames: int, scenes: int = 3) -> tuple[str, dict]:
    """The update-vs-plan table on ~100k-point clouds."""
    from fastapi.testclient import TestClient

    from multigrasp.client._builder import RequestBuilder
    from multigrasp.service.app import create_app
    from multigrasp.service.settings import Settings

    planner = Planner()
    tracker = Tracker(planner)
    plan_ms, update_ms, http_ms, points, update_cpu, plan_cpu = [], [], [], [], [], []
    load_before = _load()
    app = create_app(Settings(data_dir="/tmp/multigrasp-bench-handover", preload_hands=["inspire"]))
    builder = RequestBuilder("http://testserver")
    with TestClient(app) as client:
        for s in range(scenes):
            scene = make_scene(seed=300 + s, num_objects=4)
            clouds = [scene.render(np.random.default_rng([s, k])) for k in range(frames + 1)]
            pose = clouds[0].camera_pose
            points.append(len(clouds[0].points))
            t, cpu = time.perf_counter(), time.process_time()
            planner.plan(clouds[0].points, camera_pose=pose)
            plan_ms.append((time.perf_counter() - t) * 1000)
            plan_cpu.append((time.process_time() - cpu) * 1000)
            track = tracker.start(clouds[0].points, camera_pose=pose)
            for c in clouds[1:]:
                cpu = time.process_time()
                up = tracker.update(track, c.points, camera_pose=pose)
                update_cpu.append((time.process_time() - cpu) * 1000)
                update_ms.append(up.timing_ms["total"])
            # The SDK's own request encoding (base64, JSON), timed with the round trip.
            spec = builder.track(clouds[0].points, camera_pose=pose)
            tid = client.request(**builder.kwargs(spec)).json()["track_id"]
            for c in clouds[1:]:
                t = time.perf_counter()
                client.request(**builder.kwargs(builder.track_update(tid, c.points)))
                http_ms.append((time.perf_counter() - t) * 1000)
            client.delete(f"/v1/tracks/{tid}")
    u, h, p = np.array(update_ms), np.array(http_ms), np.array(plan_ms)
    uc, pc = np.array(update_cpu), np.array(plan_cpu)
    rows = [
        ["full plan (Planner.plan)", len(p), float(np.median(p)), float(np.percentile(p, 90))],
        ["track update (Tracker.update)", len(u), float(np.median(u)), float(np.percentile(u, 90))],
        ["track update over HTTP (points_b64)", len(h), float(np.median(h)),
         float(np.percentile(h, 90))],
        ["full plan, CPU time (all threads)", len(pc), float(np.median(pc)),
         float(np.percentile(pc, 90))],
        ["track update, CPU time (all threads)", len(uc), float(np.median(uc)),
         float(np.percentile(uc, 90))],
    ]  # fmt: skip
    text = (
        f"Clouds: {int(np.mean(points))} points on average (synthetic clutter, the simulator's "
        f"424×240 stream). Load average (1/5/15 min) before: {load_before}, after: {_load()} "
        "on 2 cores (a load above 1 inflates the wall times).\n\n"
        + table(["what", "runs", "median ms", "p90 ms"], rows)
        + f"\n\nUpdate / plan (medians): {np.median(u) / np.median(p):.3f}; the slowest update "
        f"({u.max():.0f} ms) against the fastest plan ({p.min():.0f} ms): "
        f"{u.max() / p.min():.3f}. CPU time is what the process itself spent (all its "
        "threads): under a load it is far less inflated than wall time, and an update's is "
        "close to what it takes on an idle core."
    )
    return text, {"plan_ms": plan_ms, "update_ms": update_ms, "http_ms": http_ms}


def handovers(trials: int, seed: int, methods: list[str]) -> tuple[str, dict]:
    objects = handover_objects("builtin", trials, seed)
    tracker = Tracker()
    load_before = _load()
    summaries = {}
    for method in methods:
        results = []
        for i, obj in enumerate(objects):
            r = run_handover(obj, method, seed=seed * 100_003 + i, tracker=tracker)
            results.append(r)
            print(f"{method} {i + 1}/{trials} {obj.category} {r.reason} ({r.wall_time:.0f} s)",
                  file=sys.stderr, flush=True)  # fmt: skip
        summaries[method] = summarize(results)
    cats = sorted(next(iter(summaries.values()))["categories"])
    header = ["method", "success %", *cats, "err median mm", "err p90 mm", "lost %",
              "update ms (median)", "closed", "wrist error at close mm (median)"]  # fmt: skip
    rows = []
    for method, s in summaries.items():
        e = s["tracking_error_mm"]
        rows.append(
            [method, 100 * s["success_rate"]]
            + [100 * s["categories"][c]["success_rate"] for c in cats]
            + [e["median"] if e["median"] is not None else "-",
               e["p90"] if e["p90"] is not None else "-",
               100 * s["lost_fraction"], s["update_ms"]["median"] or "-",
               s["closed"], s["wrist_error_at_close_mm"]["median"] or "-"]
        )  # fmt: skip
    reasons = "; ".join(
        f"{m}: " + ", ".join(f"{k} {v}" for k, v in s["reasons"].items())
        for m, s in summaries.items()
    )
    text = (
        f"{trials} hand-overs per method, builtin categories in turn (seed {seed}, held out: "
        "development used seed 1), the same objects, paths and starts for every method. "
        "Per-category columns are success %; closed: hand-overs in which the hand closed; the "
        "wrist error at close is the true wrist-to-grasp distance then (simulator truth, a "
        f"diagnostic). Load average (1/5/15 min) before: {load_before}, after: {_load()} on 2 "
        "cores.\n\n" + table(header, rows) + f"\n\nOutcomes: {reasons}."
    )
    return text, summaries


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=12)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--budget-frames", type=int, default=20)
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    ap.add_argument("--skip-budget", action="store_true")
    ap.add_argument("--budget-only", action="store_true", help="only the update budget")
    ap.add_argument(
        "--oracle",
        action="store_true",
        help="only the diagnostic: the same hand-overs with the true object motion in place of "
        "tracking (its own section)",
    )
    ap.add_argument("--json", default=None, help="also write the raw numbers here")
    args = ap.parse_args()
    parts, raw = [f"Date: {datetime.date.today().isoformat()}"], {}
    if args.oracle:
        text, raw["oracle"] = handovers(args.trials, args.seed, [ORACLE])
        parts.append(
            "The hand-overs of the section above with perfect tracking: the first grasp moved "
            "with the object's true pose every frame (50 ms latency, as the tracker). What "
            "fails here fails in the execution (approach, closing, release), not in tracking."
            "\n\n" + text
        )
        write_section("Dynamic grasping: oracle diagnostic", "\n\n".join(parts))
        if args.json:
            Path(args.json).write_text(json.dumps(raw, indent=2))
        return
    if args.budget_only:
        text, raw["budget"] = budget(args.budget_frames)
        write_section("Dynamic grasping: update budget", "\n\n".join([*parts, text]))
        if args.json:
            Path(args.json).write_text(json.dumps(raw, indent=2))
        return
    if not args.skip_budget:
        text, raw["budget"] = budget(args.budget_frames)
        parts.append("### Update budget\n\n" + text)
    text, raw["handover"] = handovers(args.trials, args.seed, args.methods)
    parts.append("### Simulated hand-over\n\n" + text)
    write_section("Dynamic grasping (tracking, hand-over)", "\n\n".join(parts))
    if args.json:
        Path(args.json).write_text(json.dumps(raw, indent=2))


if __name__ == "__main__":
    main()
