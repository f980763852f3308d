"""Our collision check vs. the paper's, on the same candidates of the same scenes.

The paper voxelised each posed hand at 3 mm and intersected the voxels with the scene cloud in
Open3D, one candidate at a time. We run exactly that on the planner's candidates (hand meshes
from the same posed primitives) and time it against `collision.hands_collide` (the batched
sphere check, corridor included) in one run.
Usage: python bench/collision.py [--scenes 3] [--candidates 500]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import open3d as o3d
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import full_resolution, table, write_section  # noqa: E402

from multigrasp.planning import collision  # noqa: E402
from multigrasp.planning.planner import Planner  # noqa: E402
from multigrasp.planning.preprocess import preprocess  # noqa: E402
from multigrasp.sim.scenes import make_scene  # noqa: E402


def hand_mesh(prim: dict, k: int) -> o3d.geometry.TriangleMesh:
    """Candidate k's posed capsules and boxes as one triangle mesh."""
    parts = []
    for a, b, r in zip(prim["cap_a"][k], prim["cap_b"][k], prim["cap_r"], strict=True):
        h = float(np.linalg.norm(b - a))
        cap = trimesh.creation.capsule(height=max(h, 1e-4), radius=float(r), count=[8, 8])
        T = np.eye(4)
        T[:3, :3] = collision._rotations_z_to((b - a)[None])[0]
        T[:3, 3] = (a + b) / 2
        cap.apply_transform(T)
        parts.append(cap)
    for c, R, hx in zip(prim["box_c"][k], prim["box_R"][k], prim["box_h"], strict=True):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, c
        parts.append(trimesh.creation.box(extents=2 * hx, transform=T))
    m = trimesh.util.concatenate(parts)
    return o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(m.vertices), o3d.utility.Vector3iVector(m.faces)
    )


def paper_check(hand, grasps, points: np.ndarray) -> np.ndarray:
    """(K,) bool collides: voxelise each posed hand at 3 mm, intersect with the cloud."""
    prim = collision.posed_primitives(hand, grasps.q_preshape, grasps.wrist)
    pcd_pts = o3d.utility.Vector3dVector(points.astype(np.float64))
    out = np.zeros(len(grasps), bool)
    for k in range(len(grasps)):
        grid = o3d.geometry.VoxelGrid.create_from_triangle_mesh(hand_mesh(prim, k), 0.003)
        out[k] = any(grid.check_if_included(pcd_pts))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=3)
    ap.add_argument("--candidates", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    planner = Planner()
    rows = []
    for s in range(args.scenes):
        scene = full_resolution(make_scene(seed=200 + s, num_objects=5))
        cloud = scene.render(np.random.default_rng(s))
        res = planner.plan(
            cloud.points,
            max_candidates=args.candidates,
            collision_check=False,
            top_k=100,
            seed=s,
        )
        # Re-run the stages up to the candidates so both checks see the same K grasps.
        scene = preprocess(cloud.points, rng=np.random.default_rng(s))
        grasps = planner.candidates(scene, max_candidates=args.candidates, seed=s)
        hand = res.hand
        ours = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            cs = collision.build_collision_scene(scene)
            hit_ours = collision.hands_collide(
                cs, hand, grasps.q_preshape, grasps.wrist, grasps.rotation[:, :, 0], 0.10
            )
            ours.append((time.perf_counter() - t0) * 1000)
        hit_final = collision.hands_collide(
            cs, hand, grasps.q_preshape, grasps.wrist, grasps.rotation[:, :, 0], 0.0
        )
        t0 = time.perf_counter()
        hit_paper = paper_check(hand, grasps, scene.points[~scene.on_plane])
        paper_ms = (time.perf_counter() - t0) * 1000
        ours_ms = float(np.median(ours))
        agree = float(np.mean(hit_paper == hit_final)) * 100
        rows.append(
            [
                s,
                len(grasps),
                len(cloud.points),
                paper_ms,
                ours_ms,
                paper_ms / ours_ms,
                int(hit_paper.sum()),
                int(hit_final.sum()),
                int(hit_ours.sum()),
                agree,
            ]
        )
        print(rows[-1], flush=True)
    header = [
        "scene",
        "candidates",
        "cloud points",
        "paper-style ms",
        "ours ms (with corridor)",
        "speed-up ×",
        "paper: colliding",
        "ours final pose: colliding",
        "ours with corridor: colliding",
        "agreement at final pose %",
    ]
    body = table(header, rows)
    body += (
        "\n\nPaper-style: Open3D VoxelGrid (3 mm) of each posed hand mesh, `check_if_included` "
        "over the scene's voxel points (support plane excluded), one candidate at a time. Ours: "
        "build the query structures + batched sphere check of the posed hand and its 10 cm "
        "approach corridor (median of repeats). The paper's check sees only the hand's surface "
        "voxels and no corridor or support plane, so ours flags more."
    )
    write_section("collision", body)


if __name__ == "__main__":
    main()
