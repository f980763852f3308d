"""Stage ``ranking``: exploit's weights and its confidence cut on the cell scores
(``planning.ranking``: ``LeverArmWeight``, ``AntipodalWeight``, ``ConfidenceCut``), each
applied only when its option leaves it on."""

from __future__ import annotations

from multigrasp.planning.cells import seeds_with_cells
from multigrasp.planning.context import PlanContext
from multigrasp.planning.ranking import (
    ANTIPODAL_WEIGHT,
    CONFIDENCE_CUT,
    LEVER_ARM_WEIGHT,
    ConfidenceCut,
)

DEFAULT_WEIGHTS = (LEVER_ARM_WEIGHT, ANTIPODAL_WEIGHT)


class Rank:
    name = "ranking"

    def __init__(self, weights=DEFAULT_WEIGHTS, cut: ConfidenceCut | None = CONFIDENCE_CUT):
        self.weights = tuple(weights)
        self.cut = cut

    def run(self, ctx: PlanContext) -> None:
        scores = ctx.scores
        for term in self.weights:
            if term.active(ctx):
                scores = [s * term.weight(ctx, p) for s, p in zip(scores, ctx.parts, strict=True)]
        if self.cut is not None and self.cut.active(ctx):
            before = seeds_with_cells(scores[0])
            if ctx.options.fallback > 0:  # what the cut drops is the fallback stage's input
                ctx.below_cut = [self.cut.below(ctx, s) for s in scores]
            scores = [self.cut.apply(ctx, s) for s in scores]
            ctx.count("cut_removed_seeds", before - seeds_with_cells(scores[0]))
            ctx.count("min_score", self.cut.threshold(ctx))
        ctx.scores = scores
