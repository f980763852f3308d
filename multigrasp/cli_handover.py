"""`multigrasp sim handover`: simulated human-to-robot hand-overs (``sim.handover``)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path


def register(sim_subparsers) -> None:
    """Add `handover` to the `sim` subcommands."""
    p = sim_subparsers.add_parser(
        "handover", help="hand-overs from a scripted human hand, wrist camera, servoing arm"
    )
    p.add_argument("--objects", default="builtin", help="builtin, or a folder of OBJ/URDF files")
    p.add_argument("--trials", type=int, default=12, help="hand-overs (objects in turn)")
    p.add_argument("--seed", type=int, default=0, help="run seed (same seed, same hand-overs)")
    p.add_argument(
        "--method",
        choices=["similarity", "nearest", "replan", "oracle"],
        default="similarity",
        help="similarity: representation tracking (default); nearest: nearest pose between "
        "adjacent frames; replan: a full plan every frame, no association; oracle: the true "
        "object motion (a diagnostic: what fails then is the execution)",
    )
    p.add_argument("--json", default=None, metavar="OUT", help="write the summary here")
    p.add_argument("--no-progress", action="store_true", help="no per-trial lines")
    p.set_defaults(func=_cmd_handover)


def _cmd_handover(args) -> int:
    if args.trials < 1:
        print("multigrasp: error: --trials must be >= 1", file=sys.stderr)
        return 2
    if args.objects != "builtin" and not Path(args.objects).is_dir():
        print(f"multigrasp: error: --objects {args.objects} is not a directory", file=sys.stderr)
        return 2
    from multigrasp.planning.tracker import Tracker
    from multigrasp.sim.handover import handover_objects, run_handover, summarize

    try:
        objects = handover_objects(args.objects, args.trials, args.seed)
    except ValueError as exc:
        print(f"multigrasp: error: {exc}", file=sys.stderr)
        return 2
    tracker = Tracker()
    results = []
    t0 = time.perf_counter()
    for i, obj in enumerate(objects):
        r = run_handover(obj, args.method, seed=args.seed * 100_003 + i, tracker=tracker)
        results.append(r)
        if not args.no_progress:
            err = f"{1000 * sum(r.errors) / len(r.errors):.1f} mm" if r.errors else "-"
            print(
                f"[{i + 1}/{len(objects)}] {r.category:<11} {r.name:<24} "
                f"{'ok' if r.success else r.reason:<9} frames {r.frames:3d} "
                f"lost {r.lost_frames:3d} err {err} ({r.wall_time:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    summary = summarize(results)
    summary.update(
        method=args.method,
        objects=args.objects,
        seed=args.seed,
        wall_s=round(time.perf_counter() - t0, 1),
        per_trial=[
            {
                "category": r.category,
                "name": r.name,
                "success": r.success,
                "reason": r.reason,
                "frames": r.frames,
                "lost_frames": r.lost_frames,
                "mean_error_mm": round(1000 * sum(r.errors) / len(r.errors), 2)
                if r.errors
                else None,
            }
            for r in results
        ],  # fmt: skip
    )
    text = json.dumps(summary, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n")
    print(
        f"success {summary['successes']}/{summary['trials']} "
        f"({100 * summary['success_rate']:.1f} %), "
        f"tracking error median {summary['tracking_error_mm']['median']} mm"
    )
    return 0
