"""Stage ``second_pass`` (the ``SecondPass`` term): when fewer than ``top_k`` grasps were
accepted, the seeds' next best cells go through candidates, collision and verification too,
suppressed by and counted with the grasps already accepted."""

from __future__ import annotations

from multigrasp.planning.candidates import next_cells
from multigrasp.planning.context import PlanContext
from multigrasp.planning.grasps import GraspArray
from multigrasp.planning.ranking import SECOND_PASS
from multigrasp.planning.ranking import SecondPass as SecondPassTerm
from multigrasp.planning.stages.candidates import Candidates
from multigrasp.planning.stages.collision import Collide
from multigrasp.planning.stages.verification import Verify


class SecondPass:
    name = "second_pass"

    def __init__(
        self,
        candidates: Candidates,
        collide: Collide,
        verify: Verify,
        term: SecondPassTerm = SECOND_PASS,
    ):
        self.candidates, self.collide, self.verify, self.term = candidates, collide, verify, term

    def run(self, ctx: PlanContext) -> None:
        opts = ctx.options
        if not self.term.active(ctx) or len(ctx.candidates) == 0:
            return
        if len(ctx.grasps) >= opts.top_k:
            return
        cells = next_cells(ctx.scores, ctx.cells, opts.max_candidates, opts.candidates_per_seed)
        more = self.candidates.make(ctx, cells)
        ctx.count("second_pass_candidates", len(more))
        if len(more) == 0:
            return
        free, centers, radii = self.collide.check(ctx, more)
        new = self.verify.accept(ctx, free, centers, radii, kept=ctx.grasps)
        ctx.grasps = GraspArray.concatenate([ctx.grasps, new]).sorted()
        ctx.num_candidates += len(more)
