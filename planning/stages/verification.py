"""Stage ``verification``: the returned grasps, best first (at most ``top_k``).

In score order, the survivors of the final-pose check get their approach corridor checked
(in chunks of ``CHUNK``), non-maximum suppression against the grasps already accepted, the
``ContactCheck`` term, and the exact check (python-fcl); only a grasp about to be accepted
pays for the exact check. This is NMS over the collision-free set, done greedily, without
checking corridors or exact geometry of grasps that would be suppressed anyway.
"""

from __future__ import annotations

import numpy as np

from multigrasp.planning import collision
from multigrasp.planning.context import PlanContext
from multigrasp.planning.grasps import GraspArray
from multigrasp.planning.ranking import CONTACT_CHECK

#: Survivors of the final-pose check whose corridors are checked at once.
CHUNK = 32
#: NMS radii: a grasp within both of a better accepted one is suppressed (graspnetAPI's rule).
NMS_TRANSLATION = 0.02
NMS_ROTATION = float(np.deg2rad(30.0))


class Verify:
    name = "verification"

    def __init__(self, checks=(CONTACT_CHECK,)):
        self.checks = tuple(checks)

    def run(self, ctx: PlanContext) -> None:
        ctx.grasps = self.accept(ctx, ctx.free, ctx.free_centers, ctx.radii, kept=None)
        ctx.count("accepted_first_pass", len(ctx.grasps))

    def accept(self, ctx: PlanContext, free: GraspArray, centers, radii, kept=None) -> GraspArray:
        """The accepted grasps of ``free`` (collision-free in the final pose, best first).
        ``kept``: grasps accepted by an earlier pass, which suppress and count towards top_k
        (they are not returned again)."""
        opts, cs = ctx.options, ctx.collision_scene
        checks = [t for t in self.checks if t.active(ctx)]
        accepted: list[int] = []
        budget = opts.top_k - (len(kept) if kept is not None else 0)
        near_t = [] if kept is None else list(kept.translation)
        near_R = [] if kept is None else list(kept.rotation)
        start = 0
        while start < len(free) and len(accepted) < budget:
            # The next CHUNK grasps that no grasp accepted so far suppresses: the accepted set
            # only grows, so a grasp suppressed now is suppressed when its turn comes, and
            # neither its corridor nor its posture is worth computing.
            rest = np.arange(start, len(free))
            alive = ~suppressed_by(free.translation[rest], free.rotation[rest], near_t, near_R)
            chunk = rest[alive][:CHUNK]
            start = int(chunk[-1]) + 1 if len(chunk) else len(free)
            ctx.add_count("suppressed", int((~alive[: start - int(rest[0])]).sum()))
            if len(chunk) == 0:
                break
            corridor_hit = collision.corridor_hits(
                cs, centers[chunk], radii, free.rotation[chunk, :, 0], opts.approach_distance
            )
            ctx.add_count("corridor_removed", int(corridor_hit.sum()))
            clear = chunk[~corridor_hit]
            posed = collision.PosedHands(
                collision.posed_primitives(ctx.hand, free.q_preshape[clear], free.wrist[clear]),
                centers[clear],
                radii,
            )
            for i, j in enumerate(clear.tolist()):
                if suppressed(free.translation[j], free.rotation[j], near_t, near_R):
                    ctx.add_count("suppressed", 1)
                    continue
                refused = next((t for t in checks if not t.holds(ctx, free, j)), None)
                if refused is not None:
                    ctx.add_count(f"{refused.name}_removed", 1)
                    continue
                approach = free.rotation[j, :, 0]
                if collision.verify_one(cs, posed, i, approach, opts.approach_distance):
                    accepted.append(j)
                    near_t.append(free.translation[j])
                    near_R.append(free.rotation[j])
                else:
                    ctx.add_count("verification_removed", 1)
                if len(accepted) >= budget:
                    break
        result = free.take(np.asarray(accepted, np.int64))
        result.collision_free[:] = True
        return result


def suppressed_by(
    t: np.ndarray,
    R: np.ndarray,
    kept_t: list[np.ndarray],
    kept_R: list[np.ndarray],
    translation: float = NMS_TRANSLATION,
    rotation: float = NMS_ROTATION,
) -> np.ndarray:
    """(K,) bool: grasp k at t[k] (K,3), R[k] (K,3,3) lies within `translation` (m) and
    `rotation` (rad) of a kept one (kept_t, kept_R: their translations and rotations; the rule
    of GraspArray.nms)."""
    if not kept_t or len(t) == 0:
        return np.zeros(len(t), bool)
    d = np.linalg.norm(t[:, None] - np.asarray(kept_t)[None], axis=2)  # (K,P)
    tr = np.einsum("pab,kab->kp", np.asarray(kept_R), R)
    ang = np.arccos(np.clip((tr - 1) / 2, -1, 1))
    return ((d < translation) & (ang < rotation)).any(axis=1)


def suppressed(
    t: np.ndarray,
    R: np.ndarray,
    kept_t: list[np.ndarray],
    kept_R: list[np.ndarray],
    translation: float = NMS_TRANSLATION,
    rotation: float = NMS_ROTATION,
) -> bool:
    """``suppressed_by`` of one grasp t (3,), R (3,3)."""
    return bool(suppressed_by(t[None], R[None], kept_t, kept_R, translation, rotation)[0])
