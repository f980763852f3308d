"""Stage ``nms`` (no collision check): the candidates best first, non-maximum suppressed
(``GraspArray.nms``), the first ``top_k``."""

from __future__ import annotations

import numpy as np

from multigrasp.planning.context import PlanContext


class NMS:
    name = "nms"

    def run(self, ctx: PlanContext) -> None:
        grasps = ctx.candidates.sorted().nms()
        ctx.count("suppressed", len(ctx.candidates) - len(grasps))
        ctx.grasps = grasps.take(np.arange(min(len(grasps), ctx.options.top_k)))
