"""Exact outputs of a fixed set of plans, to prove a refactor or a speed-up changed nothing.

34 plans on four builtin scenes (exploit and explore, with and without the camera pose, top_k
10 and 100 so the second pass runs; the parallel jaw's antipodal prior, augmentation, no
collision check, a grasp-type subset, explore 'uncertain'): every GraspArray field of every
returned grasp, bit for bit, plus counts and models.
Usage: python bench/plan_fingerprint.py record OUT   (writes OUT.npz, OUT.json)
       python bench/plan_fingerprint.py compare A B  (exit 1 on any difference)
"""

from __future__ import annotations

import json
import sys

import numpy as np

from multigrasp import Planner
from multigrasp.sim.scenes import make_scene

FIELDS = ["score", "antipodal_score", "type_index", "angle_index", "depth_index", "seed",
          "width", "depth", "rotation", "translation", "wrist", "pregrasp", "q_preshape",
          "q_grasp", "collision_free", "features"]  # fmt: skip


def cases():
    """(name, points, plan keyword arguments)."""
    for sc, n in [(3, 5), (6, 8), (11, 3), (21, 6)]:
        cloud = make_scene(seed=sc, num_objects=n).render(np.random.default_rng(sc))
        for mode in ["exploit", "explore"]:
            for pose in [True, False]:
                for top_k in [10, 100]:
                    if not pose and top_k == 100 and mode == "explore":
                        continue
                    kw = dict(mode=mode, seed=sc, top_k=top_k)
                    if pose:
                        kw["camera_pose"] = cloud.camera_pose
                    yield f"s{sc}_{mode}_{'pose' if pose else 'nopose'}_k{top_k}", cloud.points, kw
        if sc == 6:
            T = cloud.camera_pose
            yield "s6_pj", cloud.points, dict(hand="parallel_jaw", seed=1, camera_pose=T, top_k=20)
            yield (
                "s6_aug",
                cloud.points,
                dict(
                    augment=1,
                    seed=2,
                    camera_pose=T,
                    top_k=100,
                    max_candidates=2000,
                    candidates_per_seed=4,
                ),
            )
            yield "s6_nocoll", cloud.points, dict(collision_check=False, seed=2, top_k=30)
            yield (
                "s6_minscore0",
                cloud.points,
                dict(
                    min_score=0.0,
                    seed=2,
                    top_k=100,
                    camera_pose=T,
                    max_candidates=60,
                    num_seeds=256,
                ),
            )
            yield (
                "s6_types",
                cloud.points,
                dict(grasp_types=[0, 3, 5], seed=2, top_k=50, camera_pose=T),
            )
            yield "s6_unc", cloud.points, dict(mode="explore", explore_types="uncertain", seed=4,
                                               top_k=20, camera_pose=T)  # fmt: skip


def record(out: str) -> None:
    planner = Planner()
    arrays, meta = {}, {}
    for name, pts, kw in cases():
        r = planner.plan(pts, **kw)
        for f in FIELDS:
            arrays[f"{name}/{f}"] = np.asarray(getattr(r.grasps, f))
        meta[name] = {"n": len(r.grasps), "num_candidates": r.num_candidates, "models": r.models}
        print(name, len(r.grasps), r.num_candidates, flush=True)
    np.savez(out + ".npz", **arrays)
    with open(out + ".json", "w") as fh:
        json.dump(meta, fh, indent=1)


def compare(a: str, b: str) -> int:
    A, B = np.load(a + ".npz"), np.load(b + ".npz")
    with open(a + ".json") as fa, open(b + ".json") as fb:
        ma, mb = json.load(fa), json.load(fb)
    bad = [f"plan {k}: {ma[k]} != {mb.get(k)}" for k in ma if ma[k] != mb.get(k)]
    for k in A.files:
        if k not in B.files or A[k].shape != B[k].shape or not np.array_equal(A[k], B[k]):
            bad.append(f"array {k} differs")
    print("\n".join(bad))
    print("IDENTICAL" if not bad else f"{len(bad)} differences", f"({len(ma)} plans)")
    return 1 if bad else 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["record"]:
        record(sys.argv[2])
    else:
        sys.exit(compare(sys.argv[2], sys.argv[3]))
