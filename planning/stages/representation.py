"""Stage ``representation``: scores S and widths W (M,A,D) per seed, from the cloud and from
``augment`` randomly moved copies of it mapped back (the paper's augmentation).

Seeds that cannot become candidates are not computed (they score 0, as infeasible): none of
whose views lies in the approach cone, and with ``prune`` those whose lever-arm weight is below
the confidence cut (``planning.pruning``; exact, so the plan is the same)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from multigrasp.planning.context import Part, PlanContext
from multigrasp.planning.preprocess import object_segments
from multigrasp.planning.pruning import approach_test, hopeless_seeds
from multigrasp.planning.ranking import LEVER_ARM_WEIGHT, score_bound


class Represent:
    name = "representation"

    #: the pruning's lever-arm weights need the object segments, which need only the scene
    starts_after = "preprocess"

    def __init__(self, prune: bool = False):
        self.prune = prune

    def ahead(self, ctx: PlanContext) -> None:
        """With pruning, start the scene's object segments (``preprocess.object_segments``:
        a KD-tree and its pairs, which release the GIL) during the seeds stage."""
        if self.prune and LEVER_ARM_WEIGHT.active(ctx):
            scene = ctx.scene
            ctx.ahead("segments", lambda: object_segments(scene))

    def run(self, ctx: PlanContext) -> None:
        scene, seeds, model = ctx.scene, ctx.seeds, ctx.representation
        skip = hopeless_seeds(*reversed(score_bound(ctx))) if self.prune else None
        cone = approach_test(scene.up, scene.camera_position, ctx.options.max_approach_angle)
        rep = model.represent(
            scene.points, scene.normals, seeds, tree=scene.tree, skip=skip, approach_ok=cone
        )
        ctx.parts = [Part(rep, np.eye(3), np.zeros(3))]
        for _ in range(ctx.options.augment):
            ctx.parts.append(augmented(ctx, seeds, skip))
        if skip is not None:
            ctx.count("cut_pruned_seeds", int(skip.sum()))
        ctx.count("seeds_feasible", int((rep.scores > 0).any(axis=(1, 2)).sum()))


def augmented(ctx: PlanContext, seeds: np.ndarray, skip: np.ndarray | None = None) -> Part:
    """Represent a randomly moved copy of the scene (rotation vector ~ N(0, 0.25) rad,
    translation ~ U(±5 cm)), then map its seeds, views and frames back."""
    scene, rng = ctx.scene, ctx.rng
    R = Rotation.from_rotvec(rng.normal(0, 0.25, 3)).as_matrix()
    t = rng.uniform(-0.05, 0.05, 3)
    pts = (scene.points @ R.T + t).astype(np.float32)
    nrm = (scene.normals @ R.T).astype(np.float32)
    rep = ctx.representation.represent(pts, nrm, seeds, skip=skip)
    rep.points = scene.points[rep.seed_index].copy()
    rep.views = (rep.views @ R).astype(np.float32)
    return Part(rep, R.T, -R.T @ t)
