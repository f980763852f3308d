"""Stage ``frame``: the grasps into the frame the request asked for.

``camera`` (the default) leaves them in the cloud's frame; ``world`` maps every pose through
``camera_pose`` (camera→world): grasp frame, wrist and pre-grasp wrist, so the response's
poses and posed geometry are in the world frame, and so is ``look_again``."""

from __future__ import annotations

import numpy as np

from multigrasp.planning.context import PlanContext


class ToFrame:
    name = "frame"

    def run(self, ctx: PlanContext) -> None:
        if ctx.options.frame != "world":
            return
        T = np.asarray(ctx.options.camera_pose, np.float64)
        if ctx.look_again is not None:
            ctx.look_again = T[:3, :3] @ ctx.look_again + T[:3, 3]
        g = ctx.grasps
        g.rotation = (T[:3, :3] @ g.rotation.astype(np.float64)).astype(g.rotation.dtype)
        g.translation = (g.translation.astype(np.float64) @ T[:3, :3].T + T[:3, 3]).astype(
            g.translation.dtype
        )
        g.wrist = T @ g.wrist
        g.pregrasp = T @ g.pregrasp
