"""`multigrasp sim render`: write one simulated camera cloud (PLY) and its camera pose (JSON).

Registered on the `sim` subcommands by :func:`register`; the simulator is imported only when
the command runs, so the rest of the CLI starts without it.
"""

from __future__ import annotations

import sys


def _cmd_render(args) -> int:
    from multigrasp.sim.objects import ALL_CATEGORIES
    from multigrasp.sim.render import render_cloud, write_sample

    if args.num_objects < 1 or (args.max_points is not None and args.max_points < 100):
        print("multigrasp: error: --num-objects must be >= 1, --max-points >= 100", file=sys.stderr)
        return 2
    unknown = sorted(set(args.categories or ()) - set(ALL_CATEGORIES))
    if unknown:
        print(
            f"multigrasp: error: unknown categories {unknown}; choose from {list(ALL_CATEGORIES)}",
            file=sys.stderr,
        )
        return 2
    try:
        points, pose, scene = render_cloud(
            args.seed, args.num_objects, args.objects, args.categories, args.max_points
        )
    except ValueError as exc:
        print(f"multigrasp: error: {exc}", file=sys.stderr)
        return 2
    meta = {
        "frame": "camera (OpenCV: x right, y down, z forward), metres",
        "objects": [o.name for o in scene.objects],
        "source": {
            "command": "multigrasp sim render",
            "objects": args.objects,
            "seed": args.seed,
            "num_objects": args.num_objects,
            "categories": args.categories,
            "max_points": args.max_points,
        },
    }
    try:
        side = write_sample(args.out, points, pose, meta)
    except (OSError, ValueError) as exc:
        print(f"multigrasp: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out} ({len(points)} points) and {side}", file=sys.stderr)
    return 0


def register(sim_subparsers) -> None:
    """Add ``render`` to the ``multigrasp sim`` subcommands."""
    r = sim_subparsers.add_parser(
        "render", help="render one simulated camera cloud to PLY + camera-pose JSON"
    )
    r.add_argument(
        "--objects",
        default="builtin",
        help="'builtin' (procedural objects) or a folder of meshes (OBJ, STL, PLY, OFF, GLB, "
        "glTF) and URDFs",
    )
    r.add_argument("--num-objects", type=int, default=4, help="objects on the table")
    r.add_argument(
        "--categories",
        nargs="+",
        default=None,
        help="builtin categories to draw from (default the six mixed ones; also bottle, open, "
        "flat, scanned)",
    )
    r.add_argument("--seed", type=int, default=0, help="scene seed: same seed, same cloud")
    r.add_argument(
        "--max-points",
        type=int,
        default=None,
        help="keep at most N points (uniform subsample; default all, ~100k)",
    )
    r.add_argument(
        "--out", required=True, help="the PLY to write; its camera pose goes to <stem>.json"
    )
    r.set_defaults(func=_cmd_render)
