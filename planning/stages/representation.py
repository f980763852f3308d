"""Stage ``representation``: scores S and widths W (M,A,D) per seed, from the cloud and from
``augment`` randomly moved copies of it mapped back (the paper's augmentation)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from multigrasp.planning.context import Part, PlanContext


class Represent:
    name = "representation"

    def run(self, ctx: PlanContext) -> None:
        scene, seeds, model = ctx.scene, ctx.seeds, ctx.representation
        rep = model.represent(scene.points, scene.normals, seeds, tree=scene.tree)
        ctx.parts = [Part(rep, np.eye(3), np.zeros(3))]
        for _ in range(ctx.options.augment):
            ctx.parts.append(augmented(ctx, seeds))
        ctx.count("seeds_feasible", int((rep.scores > 0).any(axis=(1, 2)).sum()))


def augmented(ctx: PlanContext, seeds: np.ndarray) -> Part:
    """Represent a randomly moved copy of the scene (rotation vector ~ N(0, 0.25) rad,
    translation ~ U(±5 cm)), then map its seeds, views and frames back."""
    scene, rng = ctx.scene, ctx.rng
    R = Rotation.from_rotvec(rng.normal(0, 0.25, 3)).as_matrix()
    t = rng.uniform(-0.05, 0.05, 3)
    pts = (scene.points @ R.T + t).astype(np.float32)
    nrm = (scene.normals @ R.T).astype(np.float32)
    rep = ctx.representation.represent(pts, nrm, seeds)
    rep.points = scene.points[rep.seed_index].copy()
    rep.views = (rep.views @ R).astype(np.float32)
    return Part(rep, R.T, -R.T @ t)
