"""Stage ``candidates``: the best ``max_candidates`` cells (at most ``candidates_per_seed``
per seed), each as a multi-finger grasp, best first; with the ``ThumbSide`` term, each turned
so its object's centroid is on the thumb's side."""

from __future__ import annotations

from multigrasp.planning import candidates as cand
from multigrasp.planning.context import PlanContext
from multigrasp.planning.ranking import THUMB_SIDE, ThumbSide


class Candidates:
    name = "candidates"

    def __init__(self, turn: ThumbSide | None = THUMB_SIDE):
        self.turn = turn

    def run(self, ctx: PlanContext) -> None:
        opts = ctx.options
        ctx.cells = [
            cand.top_cells(s, opts.max_candidates, i, opts.candidates_per_seed)
            for i, s in enumerate(ctx.scores)
        ]
        grasps = self.make(ctx, ctx.cells)
        ctx.candidates = grasps
        ctx.num_candidates = len(grasps)
        ctx.count("candidates", len(grasps))

    def make(self, ctx: PlanContext, cells):
        """The grasps of ``cells`` (per part, rows [part, m, a, d, c]), best first, at most
        ``max_candidates``, turned thumb-side when that term is on."""
        grasps = cand.build(ctx.parts, cells, ctx.scores, ctx.hand, ctx.options.approach_distance)
        grasps = cand.best(grasps, ctx.options.max_candidates)
        if self.turn is not None and self.turn.active(ctx):
            grasps = self.turn.apply(ctx, grasps)
        return grasps
