"""Stage ``look_again``: for an empty answer, where a second view should look.

When no grasp came back and the image border cuts an object (``look_again.border_cut``), the
plan reports the mean of the cut points (``ctx.look_again``, the response's ``look_again``, in
the response frame after ``frame``) and their count (``border_cut_points``). A cell whose camera
can move looks again from ``look_again.look_again_pose`` and plans that cloud; a plate policy
built on it picked the most objects of those measured (docs/experiments.md).
"""

from __future__ import annotations

from multigrasp.planning.context import PlanContext
from multigrasp.planning.look_again import border_cut


class LookAgain:
    name = "look_again"

    def run(self, ctx: PlanContext) -> None:
        if ctx.scene is None or (ctx.grasps is not None and len(ctx.grasps)):
            return
        cut = border_cut(ctx.scene)
        if cut is None:
            return
        ctx.look_again = cut[0]
        ctx.count("border_cut_points", cut[1])
