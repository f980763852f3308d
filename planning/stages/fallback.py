"""Stage ``fallback``: collision-free grasps from below the confidence cut, in a list of their own.

With ``fallback: N`` a request also gets up to N grasps from the cells the cut dropped
(``ctx.below_cut``), through the same candidates → collision → verification → contacts → frame
stages as the ranked grasps, on a copy of the context (so nothing of the main answer changes).
They are never in ``grasps``: the cut predicts they fail, and a cell that runs out of grasps
above it may still try one (and record the trial, the data the model lacks there) rather than
stop. Only when the cut is on and dropped something; the pipeline times the whole stage.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

from multigrasp.planning.context import PlanContext
from multigrasp.planning.stages import Stage


class Fallback:
    name = "fallback"

    def __init__(self, tail: Callable[[], Sequence[Stage]]):
        self.tail = tail  # fresh stages for the below-cut cells

    def run(self, ctx: PlanContext) -> None:
        n = ctx.options.fallback
        if n == 0 or not any(s.any() for s in ctx.below_cut):
            return
        sub = dataclasses.replace(
            ctx,
            options=ctx.options.model_copy(update={"top_k": n}),
            scores=ctx.below_cut,
            cells=[],
            candidates=None,
            free=None,
            free_centers=None,
            grasps=None,
            num_candidates=0,
            timing={},
            counts={},
            notes=[],
        )
        for stage in self.tail():
            stage.run(sub)
        ctx.fallback = sub.grasps
        ctx.count("fallback_grasps", len(sub.grasps))
