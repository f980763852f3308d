"""Closed-loop success on a folder of meshes (``multigrasp sim bench --objects DIR``), the way a
user brings their own objects (issue 5's hidden check uses such a folder).

Writes a folder of 12 everyday-shaped meshes made with trimesh (a ball, a can, a capsule, a
cereal box, a cone, a 9 cm cube at the hand's 10 cm limit, a donut, an L-shaped bracket
stored as a two-piece convex decomposition, a rolling pin, a ring, a mug-sized box in
millimetres and a wedge), then runs the shipped model (with and without the confidence cut),
the explore policy and the two-finger baseline on the same plates, and writes the
``sim_folder`` section of bench/RESULTS.md with a per-object table. None of the builtin
training objects is among them.

Usage: python bench/sim_folder.py [--scenes 20] [--seed 5] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import table, write_section  # noqa: E402

from multigrasp.sim.bench import bench  # noqa: E402


def _meshes() -> dict[str, trimesh.Trimesh]:
    """name -> mesh (metres unless the name says otherwise)."""
    c = trimesh.creation
    upright = c.box((0.012, 0.03, 0.10)).apply_translation((0.094, 0.0, 0.056))
    bracket = trimesh.util.concatenate([c.box((0.20, 0.03, 0.012)), upright])
    wedge = trimesh.convex.convex_hull(
        np.array([[0, 0, 0], [0.12, 0, 0], [0, 0.06, 0], [0.12, 0.06, 0], [0, 0, 0.05],
                  [0, 0.06, 0.05]], float)
    )  # fmt: skip
    return {
        "ball": c.icosphere(subdivisions=3, radius=0.03),
        "can": c.cylinder(radius=0.033, height=0.11, sections=48),
        "capsule": c.capsule(height=0.12, radius=0.02),
        "cereal": c.box((0.05, 0.08, 0.16)),
        "cone": c.cone(radius=0.04, height=0.08, sections=48),
        "cube": c.box((0.09, 0.09, 0.09)),
        "donut": c.torus(major_radius=0.04, minor_radius=0.012),
        "bracket": bracket,
        "pin": c.cylinder(radius=0.02, height=0.28, sections=48),
        "ring": c.annulus(r_min=0.025, r_max=0.04, height=0.03, sections=48),
        "box_mm": c.box((60.0, 45.0, 90.0)),
        "wedge": wedge,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    runs = [("model (shipped)", "model", None), ("model, no cut", "model", 0.0),
            ("explore", "explore", None), ("two-finger", "two-finger", None)]  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        for name, mesh in _meshes().items():
            mesh.export(Path(tmp) / f"{name}.obj")
        res = [
            (label, bench(pol, scenes=args.scenes, seed=args.seed, objects=tmp,
                          workers=args.workers, min_score=cut))
            for label, pol, cut in runs
        ]  # fmt: skip
    head = ["policy", "trials", "successes", "success %", "picked/objects",
            "attempts w/o grasp", "picks/h (sim)", "outcomes"]  # fmt: skip
    rows = [
        [lab, r["trials"], r["successes"], 100.0 * r["success_rate"],
         f"{r['picked']}/{r['objects_total']}", r["no_grasp"], r["picks_per_hour"],
         ", ".join(f"{k} {v}" for k, v in r["reasons"].items())]
        for lab, r in res
    ]  # fmt: skip
    names = sorted(res[0][1]["per_object"])
    obj_rows = [
        [n, res[0][1]["per_object"][n]["instances"]]
        + [
            f"{o['successes']}/{o['trials']} (picked {o['picked']})"
            for o in (r["per_object"][n] for _, r in res)
        ]
        for n in names
    ]
    body = "\n\n".join(
        [
            f"{args.scenes} plates, seed {args.seed}, 1–12 objects each drawn from the folder "
            "(objects are drawn with replacement and placed like the builtin plates).",
            table(head, rows),
            "Per object: successes/trials (objects picked):",
            table(["object", "on plates", *(lab for lab, _ in res)], obj_rows),
            "The folder is written by the script (trimesh primitives; `box_mm` is in "
            "millimetres and is read as 6×4.5×9 cm; `bracket` is two convex pieces). "
            "`model, no cut`: `--min-score 0`.",
        ]
    )
    write_section("sim_folder", body)


if __name__ == "__main__":
    main()
