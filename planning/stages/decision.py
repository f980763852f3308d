"""Stage ``decision``: a score per cell (M,A,D,C) for every part.

``Decide`` (exploit): the decision model's success probability, or the antipodal prior
without one, over the cells the hand can take inside the approach cone and, with the
``AntipodalFloor`` term, at or above the antipodal floor. ``Explore`` (the paper's
data-collection policy): per seed one grasp type, drawn uniformly (or by the model's
uncertainty, ``explore_types='uncertain'``), at its best cell by antipodal score.
"""

from __future__ import annotations

import numpy as np

from multigrasp.errors import InvalidParameterError
from multigrasp.models.features import needs_points, neighbour_cloud
from multigrasp.planning.cells import (
    explore_cells,
    in_approach_cone,
    ranked_cells,
    seeds_with_cells,
    uncertain_types,
    valid_cells,
)
from multigrasp.planning.context import PlanContext
from multigrasp.planning.pruning import score_ceiling
from multigrasp.planning.ranking import (
    ANTIPODAL_FLOOR,
    ANTIPODAL_WEIGHT,
    AntipodalFloor,
    score_bound,
)


def _valid(ctx: PlanContext) -> list[np.ndarray]:
    cone = [in_approach_cone(ctx.scene, p.rep, ctx.options.max_approach_angle) for p in ctx.parts]
    ctx.count("seeds_in_cone", int(cone[0].sum()))
    return [
        valid_cells(p.rep, ctx.allowed, ok, ctx.feasibility)
        for p, ok in zip(ctx.parts, cone, strict=True)
    ]


class Decide:
    """``prune``: the model runs only on rows whose cells the ranking's weights and cut can
    leave above the cut (``planning.pruning``; exact, so the plan is the same)."""

    name = "decision"
    #: the raw cloud a points-reading model looks neighbourhoods up in needs only the scene
    starts_after = "preprocess"

    def __init__(self, floor: AntipodalFloor | None = ANTIPODAL_FLOOR, prune: bool = False):
        self.floor = floor
        self.prune = prune

    def ahead(self, ctx: PlanContext) -> None:
        """Start the thinned raw cloud and its KD-tree (``features.neighbour_cloud``) for a
        model that reads raw neighbourhoods: work that releases the GIL, overlapping the
        seeds and the representation."""
        if ctx.decision is not None and needs_points(ctx.decision.input):
            raw = ctx.scene.raw_points
            ctx.ahead("neighbour_cloud", lambda: neighbour_cloud(raw))

    def run(self, ctx: PlanContext) -> None:
        floor = self.floor if self.floor is not None and self.floor.active(ctx) else None
        tau, weight = score_bound(ctx) if self.prune else (0.0, None)
        scores = []
        for part, valid in zip(ctx.parts, _valid(ctx), strict=True):
            if len(part.rep) and floor is not None:
                before = seeds_with_cells(valid)
                valid &= floor.mask(ctx, part.rep)
                if part is ctx.parts[0]:
                    ctx.count("floor_removed_seeds", before - seeds_with_cells(valid))
            ceiling = None
            if tau > 0:
                aw = (
                    ANTIPODAL_WEIGHT.weight(ctx, part)[..., 0]
                    if ANTIPODAL_WEIGHT.active(ctx)
                    else None
                )
                ceiling = score_ceiling(weight, aw, part.rep.scores.shape)
            points = ctx.collect("neighbour_cloud") or ctx.scene.raw_points
            scores.append(
                ranked_cells(part.rep, ctx.hand, valid, ctx.decision, points, ceiling, tau)
            )
        ctx.scores = scores
        ctx.count("seeds_scored", seeds_with_cells(scores[0]))


class Explore:
    name = "decision"

    def run(self, ctx: PlanContext) -> None:
        uncertain = ctx.options.explore_types == "uncertain"
        if uncertain and ctx.decision is None:
            raise InvalidParameterError(
                f"explore_types='uncertain' needs a decision model for hand {ctx.hand.name!r}"
            )
        scores = []
        for part, valid in zip(ctx.parts, _valid(ctx), strict=True):
            rep = part.rep
            M = len(rep)
            if M == 0:
                A, D = rep.scores.shape[1:]
                scores.append(np.zeros((0, A, D, len(ctx.hand.grasp_types)), np.float32))
                continue
            if uncertain:
                types = uncertain_types(
                    ctx.decision, rep, ctx.hand, ctx.scene.raw_points, valid, ctx.rng
                )
            else:  # the paper's data-collection policy: a random allowed type
                types = ctx.rng.choice(np.flatnonzero(ctx.allowed), size=M)
            scores.append(explore_cells(valid, rep.scores, types, ctx.rng))
        ctx.scores = scores
        ctx.count("seeds_scored", seeds_with_cells(scores[0]))
