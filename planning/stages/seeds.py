"""Stage ``seeds``: the grasp points, ``num_seeds`` of the scene's object voxels
(``preprocess.select_seeds``)."""

from __future__ import annotations

from multigrasp.planning.context import PlanContext
from multigrasp.planning.preprocess import select_seeds


class Seeds:
    name = "seeds"

    def run(self, ctx: PlanContext) -> None:
        ctx.seeds = select_seeds(ctx.scene, ctx.options.num_seeds, ctx.rng)
        ctx.count("seeds", int(len(ctx.seeds)))
