"""Stage ``collision``: every candidate's pre-shaped hand, in its final pose, against the
scene (sphere covers, ``collision.covers_collide``) and, with the ``UnseenSpace`` term,
against space the camera never observed; the survivors go on best first."""

from __future__ import annotations

import numpy as np

from multigrasp.planning import collision
from multigrasp.planning.context import PlanContext
from multigrasp.planning.grasps import GraspArray
from multigrasp.planning.ranking import UNSEEN_SPACE


class Collide:
    name = "collision"

    def __init__(self, checks=(UNSEEN_SPACE,)):
        self.checks = tuple(checks)

    def run(self, ctx: PlanContext) -> None:
        if len(ctx.candidates) == 0:  # nothing to check: no collision scene to build
            ctx.free, ctx.free_centers, ctx.radii = ctx.candidates, None, None
            return
        if ctx.collision_scene is None:
            ctx.collision_scene = collision.build_collision_scene(ctx.scene)
        ctx.free, ctx.free_centers, ctx.radii = self.check(ctx, ctx.candidates)

    def check(self, ctx: PlanContext, grasps: GraspArray):
        """(free grasps best first, their sphere centres (K',S,3), radii (S,))."""
        centers, radii = collision.posed_spheres(ctx.hand, grasps.q_preshape, grasps.wrist)
        hit = collision.covers_collide(ctx.collision_scene, centers, radii)
        ctx.add_count("collision_removed", int(hit.sum()))
        for term in self.checks:
            if term.active(ctx):
                extra = term.hits(ctx, centers, radii)
                ctx.add_count(f"{term.name}_removed", int((extra & ~hit).sum()))
                hit |= extra
        order = np.flatnonzero(~hit)[np.argsort(-grasps.score[~hit], kind="stable")]
        return grasps.take(order), centers[order], radii
