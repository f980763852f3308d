"""Why objects are left on the plate (issue 22, item 3), on development plates.

Clears plates of each builtin category with the shipped model and the below-cut fallback
(in this process, one worker) and records, for every attempt: whether the plan had a grasp
and, if not, the planner stage that ran out (``clearing.no_grasp_stage``); for every executed
grasp, where it was on its object: the distance (m) of the grasp point from the object's
centre of mass along the object's long axis and across it, the angle (deg) between the
closing direction and that axis, the approach's tilt from vertical, the grasp type, and the
trial's outcome. Prints tables per category and writes the raw rows as JSON (``--json``).

Development only: the default seed (101) is not a held-out seed.

Usage: python bench/left_behind.py [--scenes 8] [--seed 101] [--categories bottle open ...]
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from dataclasses import replace

import numpy as np

from multigrasp.hands.hand import get_hand
from multigrasp.models.decision import WEIGHTS_DIR
from multigrasp.planning.planner import Planner
from multigrasp.sim import clearing
from multigrasp.sim.objects import ALL_CATEGORIES


def _long_axis(mesh) -> np.ndarray:
    """(3,) unit principal axis of largest extent of a mesh (its own frame)."""
    v = mesh.vertices - mesh.vertices.mean(0)
    _, _, vt = np.linalg.svd(v, full_matrices=False)
    return vt[0]


def run(
    categories,
    scenes: int,
    seed: int,
    weights: str | None,
    options: dict | None = None,
    plane_clearance: float | None = None,
) -> list[dict]:
    """Clear ``scenes`` plates of each category; ``options``: plan options to override (a
    development experiment, e.g. ``{"centroid_scale": 0.04}``); ``plane_clearance``: the
    collision check's keep-out height above the support plane (m; None: its default)."""
    from multigrasp.planning import collision

    if plane_clearance is not None:
        build = collision.build_collision_scene
        collision.build_collision_scene = lambda scene, c=plane_clearance: build(scene, c)
    hand = get_hand("inspire")
    planner = Planner(weights_dir=weights or WEIGHTS_DIR)
    pol = replace(clearing.POLICIES["model"], fallback="below-cut")
    rows: list[dict] = []
    last: dict = {}
    plan0 = planner.plan

    def plan(points, **kw):
        res = plan0(points, **{**kw, **(options or {})})
        last["g"] = res.grasps
        return res

    planner.plan = plan
    run0 = clearing.run_trial

    def run_trial(world, grasp, camera_pose, hand_, rng):
        g = last["g"]
        c_world = camera_pose[:3, :3] @ g.translation[0] + camera_pose[:3, 3]
        rot = camera_pose[:3, :3] @ g.rotation[0]  # x approach, y closing
        poses = world.object_poses()
        live = np.flatnonzero(~world.removed)
        d = [np.linalg.norm(poses[i][:3, 3] - c_world) for i in live]
        i = int(live[int(np.argmin(d))])
        obj = world.scene.objects[i]
        axis = poses[i][:3, :3] @ _long_axis(obj.mesh)
        off = c_world - poses[i][:3, 3]
        along = float(abs(off @ axis))
        res = run0(world, grasp, camera_pose, hand_, rng)
        rows.append(
            {
                "category": obj.category,
                "name": obj.name,
                "size": obj.size,
                "along_m": along,
                "across_m": float(np.linalg.norm(off - (off @ axis) * axis)),
                "close_axis_deg": float(np.degrees(np.arccos(min(1.0, abs(rot[:, 1] @ axis))))),
                "tilt_deg": float(np.degrees(np.arccos(min(1.0, max(-1.0, -rot[2, 0]))))),
                "type": hand.grasp_types[int(g.type_index[0])].name,
                "score": float(g.score[0]),
                "reason": res.reason,
                "success": bool(res.success),
            }
        )
        return res

    clearing.run_trial = run_trial
    attempt0 = clearing._attempt

    def attempt(world, *a, **kw):
        if "start" not in last:  # the plate as the first attempt sees it
            last["start"] = where(world)
        last["world"] = world
        return attempt0(world, *a, **kw)

    clearing._attempt = attempt
    try:
        for cat in categories:
            for k in range(scenes):
                last.pop("start", None)
                plate = clearing.clear_plate(seed, k, pol, planner, hand, categories=(cat,))
                left = plate.num_objects - plate.picked
                rows.append(
                    {
                        "category": cat,
                        "plate": k,
                        "objects": plate.num_objects,
                        "left": left,
                        "no_grasp": [a.why for a in plate.attempts if not a.executed],
                        "fallback": [a.why for a in plate.attempts if a.fallback],
                        "start": last.get("start", []),
                        "end": where(last["world"]) if left and "world" in last else [],
                    }
                )
    finally:
        clearing.run_trial = run0
        clearing._attempt = attempt0
    return rows


def where(world) -> list[dict]:
    """Each object on the plate: ``crowded`` (another object's observed points within
    ``CROWDED`` of its own), ``border`` (its observed points within ``VIEW_EDGE_BAND`` of the
    view's border: the image cuts it), ``unseen`` (no point observed), from one render of the
    objects still on the table."""
    from scipy.spatial import cKDTree

    from multigrasp.planning.collision import VIEW_EDGE_BAND
    from multigrasp.planning.preprocess import inside_view, view_bounds

    live = np.flatnonzero(~world.removed)
    if len(live) == 0:
        return []
    cloud = clearing._live_scene(world, ~world.removed).render(np.random.default_rng(0))
    view = view_bounds(cloud.points)
    out = []
    for j, i in enumerate(live):  # labels index the rendered (live) objects in order
        mine = cloud.points[cloud.labels == j]
        others = cloud.points[(cloud.labels >= 0) & (cloud.labels != j)]
        crowded = bool(len(mine) and len(others)) and bool(
            cKDTree(others).query(mine, distance_upper_bound=CROWDED)[0].min() < CROWDED
        )
        border = bool(len(mine)) and view is not None and bool(
            inside_view(view, mine).min() < VIEW_EDGE_BAND
        )
        obj = world.scene.objects[i]
        out.append({"name": obj.name, "category": obj.category, "crowded": crowded,
                    "border": border, "unseen": not len(mine)})  # fmt: skip
    return out


#: Observed points of two objects this close (m) make them crowded: a finger (16 mm) does
#: not fit between them.
CROWDED = 0.01


def single_object_funnel(category: str, seeds: range, weights: str | None = None) -> dict:
    """Plans (one each, no execution) on plates holding one object of ``category`` alone:
    how many come back empty with the shipped cut, without it (``min_score`` 0), and without
    it when the support plane is not an obstacle or when the observed points are not (the
    plane test, then the point test, removed from the collision check): which of the cut, the
    table and the object itself leaves it without a grasp. Development seeds only."""
    from multigrasp.planning import collision
    from multigrasp.sim.scenes import make_scene

    hand = get_hand("inspire")
    planner = Planner(weights_dir=weights or WEIGHTS_DIR)
    build = collision.build_collision_scene
    modes = {"cut": {}, "no cut": {"min_score": 0.0}, "no cut, no table": {"min_score": 0.0},
             "no cut, no points": {"min_score": 0.0}}  # fmt: skip
    empty = dict.fromkeys(modes, 0)
    try:
        for mode, kw in modes.items():

            def patched(scene, plane_clearance=0.004, mode=mode):
                cs = build(scene, plane_clearance)
                if mode.endswith("no table"):
                    cs.plane = None
                if mode.endswith("no points"):
                    cs.by_x = None
                return cs

            collision.build_collision_scene = patched
            for s in seeds:
                cloud = make_scene(s, num_objects=1, categories=[category]).render()
                res = planner.plan(cloud.points, camera_pose=cloud.camera_pose, hand=hand,
                                   seed=s, top_k=1, num_seeds=512, **kw)  # fmt: skip
                empty[mode] += len(res.grasps) == 0
    finally:
        collision.build_collision_scene = build
    return {"plates": len(seeds), **empty}


def report(rows: list[dict]) -> str:
    trials = [r for r in rows if "reason" in r]
    plates = [r for r in rows if "plate" in r]
    out = []
    by = defaultdict(list)
    for r in trials:
        by[r["category"]].append(r)
    for cat in sorted({r["category"] for r in plates}):
        ps = [p for p in plates if p["category"] == cat]
        n, left = sum(p["objects"] for p in ps), sum(p["left"] for p in ps)
        ng = Counter(w for p in ps for w in p["no_grasp"])
        fb = Counter(w for p in ps for w in p["fallback"])
        ts = by[cat]
        ok = [t for t in ts if t["success"]]
        bad = [t for t in ts if not t["success"]]
        out.append(
            f"{cat}: left {left}/{n}; trials {len(ts)}, ok {len(ok)}; outcomes "
            f"{dict(Counter(t['reason'] for t in ts))}; no grasp by stage {dict(ng)}; "
            f"fallback after {dict(fb)}"
        )
        for label, group in (("ok", ok), ("failed", bad)):
            if group:
                a = np.array([[t["along_m"], t["across_m"], t["close_axis_deg"], t["tilt_deg"]]
                              for t in group])  # fmt: skip
                out.append(
                    f"  {label:>6}: median along {100 * np.median(a[:, 0]):.1f} cm, across "
                    f"{100 * np.median(a[:, 1]):.1f} cm, closing vs long axis "
                    f"{np.median(a[:, 2]):.0f} deg, tilt {np.median(a[:, 3]):.0f} deg; types "
                    f"{dict(Counter(t['type'] for t in group).most_common(4))}"
                )
        names = Counter(t["name"] for t in bad)
        out.append(f"  failed by object: {dict(names)}")
        start = [o for p in ps for o in p.get("start", [])]
        end = [o for p in ps for o in p.get("end", [])]
        out.append(f"  {_where_line(start, 'at the start')}; {_where_line(end, 'left')}")
    return "\n".join(out)


def _where_line(objs: list[dict], label: str) -> str:
    n = len(objs)
    if n == 0:
        return f"{label}: none"
    c = Counter("unseen" if o["unseen"] else "border" if o["border"] else
                "crowded" if o["crowded"] else "alone" for o in objs)  # fmt: skip
    return f"{label} {n}: " + ", ".join(f"{k} {100 * v / n:.0f} %" for k, v in sorted(c.items()))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--seed", type=int, default=101)
    ap.add_argument("--categories", nargs="+", default=list(ALL_CATEGORIES))
    ap.add_argument("--weights", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--plane-clearance", type=float, default=None)
    ap.add_argument("--single", type=int, default=0, help="single-object funnel on N seeds")
    ap.add_argument("--option", nargs="*", default=[], metavar="KEY=VALUE", help="plan options")
    args = ap.parse_args()
    opts = {k: json.loads(v) for k, v in (o.split("=", 1) for o in args.option)}
    if args.single:
        for c in args.categories:
            seeds = range(200, 200 + args.single)
            print(c, single_object_funnel(c, seeds, args.weights), flush=True)
        return
    rows = run(args.categories, args.scenes, args.seed, args.weights, opts, args.plane_clearance)
    print(report(rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
