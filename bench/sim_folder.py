"""Closed-loop success on folders of meshes (``multigrasp sim bench --objects DIR``), the way a
user brings their own objects (issue 5's hidden check uses such a folder).

Writes two folders made with trimesh and runs the shipped model (with and without the
confidence cut), the explore policy and the two-finger baseline on the same plates of each,
then writes the ``sim_folder`` section of bench/RESULTS.md with per-object tables. None of the
builtin training objects is among them.

- **A**, 22 everyday shapes: 12 primitives (a ball, a can, a capsule, a cereal box, a cone, a
  9 cm cube at the hand's 10 cm limit, a donut, an L-shaped bracket stored as a two-piece
  convex decomposition, a rolling pin, a ring, a mug-sized box in millimetres and a wedge)
  and 10 household shapes, most of them single non-convex pieces that the simulator
  decomposes (a bowl, a mug with a handle, a drinking glass, a banana, a hammer, a bottle, a
  tea box, a spray can, a flat wrench, an apple).
- **B**, 18 shapes sized like YCB objects, written after A's results were known: a cracker box
  (6×16×21 cm), a mustard-like elliptic bottle, a tuna can, a pudding box, tennis and golf
  balls, a marker, a drill (a barrel and a grip), an open pitcher wider than the hand, a hex
  nut with its hole, a pear, a 3 cm block, a Duplo brick, a T-bar, an 18 cm plate, a 9 cm jar,
  a triangular prism and a sponge.

Usage: python bench/sim_folder.py [--scenes 30] [--seed 5] [--workers 2]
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
from scipy.stats import binomtest  # noqa: E402

from multigrasp.sim.bench import bench  # noqa: E402


def folder_a() -> dict[str, trimesh.Trimesh]:
    """Folder A: name -> mesh (metres unless the name says otherwise)."""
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
        **_household(),
    }


def _cup(radius: float, height: float, wall: float) -> trimesh.Trimesh:
    """An open-topped cylinder (m) with a ``wall``-thick side and bottom."""
    c = trimesh.creation
    inside = c.cylinder(radius=radius - wall, height=height, sections=48)
    inside.apply_translation((0.0, 0.0, wall))
    return c.cylinder(radius=radius, height=height, sections=48).difference(inside)


def _household() -> dict[str, trimesh.Trimesh]:
    """Ten household shapes (m); all but four are single non-convex pieces."""
    c = trimesh.creation
    shell = c.icosphere(subdivisions=4, radius=0.07).difference(
        c.icosphere(subdivisions=4, radius=0.064)
    )
    bowl = shell.difference(c.box((0.3, 0.3, 0.3)).apply_translation((0.0, 0.0, 0.16)))
    handle = c.torus(major_radius=0.025, minor_radius=0.006)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    mug = _cup(0.04, 0.095, 0.004).union(handle.apply_translation((0.045, 0.0, 0.0)))
    # a banana: tapering convex segments along a 9 cm arc
    arc = np.linspace(-0.9, 0.9, 10)
    balls = [
        c.icosphere(subdivisions=2, radius=0.018 * (1 - 0.4 * abs(t))).apply_translation(
            (0.09 * np.sin(t), 0.0, 0.09 * np.cos(t) - 0.09)
        )
        for t in arc
    ]
    banana = trimesh.boolean.union(
        [trimesh.convex.convex_hull(np.vstack([a.vertices, b.vertices]))
         for a, b in zip(balls[:-1], balls[1:], strict=True)]
    )  # fmt: skip
    hammer = c.box((0.25, 0.025, 0.02)).union(
        c.box((0.03, 0.09, 0.03)).apply_translation((0.11, 0.0, 0.0))
    )
    wrench = c.box((0.18, 0.02, 0.008)).union(
        c.cylinder(radius=0.02, height=0.008).apply_translation((0.09, 0.0, 0.0))
    )
    profile = np.array([[0, 0], [0.033, 0], [0.033, 0.14], [0.014, 0.19], [0.014, 0.22],
                        [0, 0.22]], float)  # fmt: skip
    return {
        "bowl": bowl,
        "mug": mug,
        "glass": _cup(0.032, 0.11, 0.003),
        "banana": banana,
        "hammer": hammer,
        "bottle": c.revolve(profile, sections=48),
        "teabox": c.box((0.07, 0.07, 0.12)),
        "spray": c.cylinder(radius=0.026, height=0.18, sections=48),
        "wrench": wrench,
        "apple": c.icosphere(subdivisions=3, radius=0.04).apply_scale((1.0, 1.0, 0.9)),
    }


def folder_b() -> dict[str, trimesh.Trimesh]:
    """Folder B: name -> mesh (m), shapes and sizes like YCB objects."""
    c = trimesh.creation
    mustard = c.cylinder(radius=1.0, height=0.19, sections=48).apply_scale((0.03, 0.048, 1.0))
    barrel = c.cylinder(radius=0.025, height=0.16, sections=32)
    barrel.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    drill = barrel.union(c.box((0.04, 0.035, 0.12)).apply_translation((0.03, 0.0, -0.07)))
    pitcher = _cup(0.055, 0.19, 0.003)
    nut = c.cylinder(radius=0.025, height=0.014, sections=6).difference(
        c.cylinder(radius=0.011, height=0.05, sections=24)
    )
    pear = trimesh.convex.convex_hull(
        np.vstack([c.icosphere(2, 0.035).vertices, c.icosphere(2, 0.022).vertices + (0, 0, 0.045)])
    )
    tee = c.box((0.12, 0.03, 0.03)).union(
        c.box((0.03, 0.03, 0.10)).apply_translation((0, 0, -0.065))
    )
    tri = np.array([[0, 0, 0], [0.07, 0, 0], [0.035, 0.06, 0]], float)
    return {
        "cracker": c.box((0.06, 0.16, 0.21)),
        "mustard": mustard,
        "tuna": c.cylinder(radius=0.043, height=0.033, sections=48),
        "pudding": c.box((0.035, 0.09, 0.11)),
        "tennis": c.icosphere(3, 0.033),
        "golf": c.icosphere(3, 0.021),
        "marker": c.cylinder(radius=0.009, height=0.13, sections=24),
        "drill": drill,
        "pitcher": pitcher,
        "nut": nut,
        "pear": pear,
        "block": c.box((0.03, 0.03, 0.03)),
        "duplo": c.box((0.032, 0.064, 0.024)),
        "tee": tee,
        "plate": c.cylinder(radius=0.09, height=0.014, sections=48),
        "jar": c.cylinder(radius=0.045, height=0.09, sections=48),
        "prism": trimesh.convex.convex_hull(np.vstack([tri, tri + (0, 0, 0.14)])),
        "sponge": c.box((0.045, 0.07, 0.11)),
    }


def write_folder(meshes: dict[str, trimesh.Trimesh], folder: Path) -> Path:
    """``folder``/<name>.obj for every mesh (what ``sim bench --objects`` reads); ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, mesh in meshes.items():
        mesh.export(folder / f"{name}.obj")
    return folder


def _interval(successes: int, trials: int) -> str:
    """Wilson 95 % interval of a success rate, in percent."""
    if trials == 0:
        return "–"
    ci = binomtest(successes, trials).proportion_ci(0.95, method="wilson")
    return f"{100 * ci.low:.0f}–{100 * ci.high:.0f}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=30)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    runs = [("model (shipped)", "model", None), ("model, no cut", "model", 0.0),
            ("explore", "explore", None), ("two-finger", "two-finger", None)]  # fmt: skip
    parts = [
        f"{args.scenes} plates per folder, seed {args.seed}, 1–12 objects each drawn from the "
        "folder (objects are drawn with replacement and placed like the builtin plates). "
        "95 % interval: Wilson's, of the success rate over the trials."
    ]
    for label, meshes in (("A", folder_a()), ("B", folder_b())):
        with tempfile.TemporaryDirectory() as tmp:
            write_folder(meshes, Path(tmp))
            res = [
                (lab, bench(pol, scenes=args.scenes, seed=args.seed, objects=tmp,
                            workers=args.workers, min_score=cut))
                for lab, pol, cut in runs
            ]  # fmt: skip
        parts += [f"**Folder {label}** ({len(meshes)} meshes):", *_tables(res)]
    parts.append(
        "Both folders are written by the script (trimesh primitives and booleans). A: `box_mm` "
        "is in millimetres and is read as 6×4.5×9 cm; `bracket` is two convex pieces; bowl, "
        "mug, glass, banana, hammer, wrench, donut and ring are single non-convex pieces, "
        "simulated as their V-HACD parts. B: the pitcher, the nut and the drill are non-convex "
        "pieces. `model, no cut`: `--min-score 0`."
    )
    write_section("sim_folder", "\n\n".join(parts))


def _tables(res: list[tuple[str, dict]]) -> list[str]:
    """The summary table and the per-object table of one folder's runs."""
    head = ["policy", "trials", "successes", "success %", "95 % interval", "picked/objects",
            "attempts w/o grasp", "picks/h (sim)", "outcomes"]  # fmt: skip
    rows = [
        [lab, r["trials"], r["successes"], 100.0 * r["success_rate"],
         _interval(r["successes"], r["trials"]), f"{r['picked']}/{r['objects_total']}",
         r["no_grasp"], r["picks_per_hour"],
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
    return [
        table(head, rows),
        "Per object: successes/trials (objects picked):",
        table(["object", "on plates", *(lab for lab, _ in res)], obj_rows),
    ]


if __name__ == "__main__":
    main()
