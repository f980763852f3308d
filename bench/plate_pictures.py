"""Top-down pictures of a simulated plate and the grasps the planner finds on it (issue 22,
item 3): the rendered cloud in the world frame (table points grey, objects coloured by
height), every returned grasp as its closing segment (the contact width, the grasp point a
dot; green above the confidence cut, orange the best ``fallback`` grasps below it), and a
caption with the plan's ``no_grasp`` reason when there is none.

Usage: python bench/plate_pictures.py --seed 101 --categories bottle --out docs/img/x.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from multigrasp.hands.hand import get_hand  # noqa: E402
from multigrasp.models.decision import WEIGHTS_DIR  # noqa: E402
from multigrasp.planning.planner import Planner  # noqa: E402
from multigrasp.planning.response import diagnostics  # noqa: E402
from multigrasp.sim.scenes import make_scene  # noqa: E402


def picture(seed: int, categories: list[str], num_objects: int, out: Path, top_k: int = 5) -> str:
    """Write the PNG; returns its caption."""
    scene = make_scene(seed, num_objects=num_objects, categories=categories)
    cloud = scene.render()
    planner = Planner(weights_dir=WEIGHTS_DIR)
    res = planner.plan(
        cloud.points, camera_pose=cloud.camera_pose, hand=get_hand("inspire"), seed=seed,
        top_k=top_k, num_seeds=512, fallback=top_k,
    )  # fmt: skip
    pose = cloud.camera_pose
    world = cloud.points @ pose[:3, :3].T + pose[:3, 3]
    fig, ax = plt.subplots(figsize=(4.2, 3.4), dpi=110)
    table = cloud.labels < 0
    ax.scatter(*world[table, :2].T, s=0.2, c="0.85", linewidths=0)
    ax.scatter(*world[~table, :2].T, s=0.4, c=world[~table, 2], cmap="viridis", linewidths=0)
    for grasps, colour in ((res.fallback, "tab:orange"), (res.grasps, "tab:green")):
        if grasps is None:
            continue
        for k in range(len(grasps)):
            c = pose[:3, :3] @ grasps.translation[k] + pose[:3, 3]
            y = pose[:3, :3] @ grasps.rotation[k][:, 1]
            w = float(grasps.width[k]) / 2
            ax.plot(*np.stack([c - w * y, c + w * y])[:, :2].T, c=colour, lw=1.5)
            ax.plot(*c[:2], "o", c=colour, ms=2.5)
    names = ", ".join(o.name for o in scene.objects)
    if len(res.grasps):
        caption = f"{len(res.grasps)} grasps above the cut (best {res.grasps.score[0]:.2f})"
    else:
        caption = diagnostics(res)[0]["message"]
    nf = 0 if res.fallback is None else len(res.fallback)
    caption += f"; {nf} below it"
    ax.set_title(f"seed {seed}: {names}\n{caption}", fontsize=6)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=5)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return caption


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=101)
    ap.add_argument("--categories", nargs="+", default=None)
    ap.add_argument("--objects", type=int, default=4)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    print(picture(args.seed, args.categories, args.objects, Path(args.out)))


if __name__ == "__main__":
    main()
