"""Stage ``verification``: the returned grasps, best first (at most ``top_k``).

In score order, each survivor of the final-pose check that no accepted grasp suppresses
(non-maximum suppression) gets its approach corridor checked, the ``ContactCheck`` term and
the exact check (python-fcl), and is accepted if all pass: NMS over the collision-free set,
done greedily. Corridors and postures are computed in batches, for the next ``CHUNK`` grasps
that would survive suppression if every one before them were accepted, so a grasp that an
accepted one suppresses pays for nothing; the order of the decisions, and so the result, is
that of the one-by-one greedy walk.
"""

from __future__ import annotations

import numpy as np

from multigrasp.planning import collision
from multigrasp.planning.context import PlanContext
from multigrasp.planning.grasps import GraspArray, greedy_keep, near_pairs
from multigrasp.planning.ranking import CONTACT_CHECK
from multigrasp.planning.threads import background

#: Survivors of the final-pose check whose corridors are checked at once.
CHUNK = 16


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
        n = len(free)
        # suppressed by an accepted grasp; updated at each acceptance, one vector test
        gone = np.zeros(n, bool)
        if kept is not None and len(kept) and n:
            gone = suppressed_by(free.translation, free.rotation, kept.translation, kept.rotation)
        posed: dict[int, tuple[collision.PosedHands, int]] = {}  # corridor clear: its posture
        checked = np.zeros(n, bool)  # corridor computed
        for j in range(n):
            if len(accepted) >= budget:
                break
            if gone[j]:
                ctx.add_count("suppressed", 1)
                continue
            if not checked[j]:
                batch = _tentative(free, np.flatnonzero(~gone[j:] & ~checked[j:]) + j)
                checked[batch] = True
                hit = collision.corridor_hits(
                    cs, centers[batch], radii, free.rotation[batch, :, 0], opts.approach_distance
                )
                ctx.add_count("corridor_removed", int(hit.sum()))
                clear = batch[~hit]
                if len(clear) == 0:
                    continue
                hands = collision.PosedHands(
                    collision.posed_primitives(ctx.hand, free.q_preshape[clear], free.wrist[clear]),
                    centers[clear],
                    radii,
                )
                posed.update({int(c): (hands, i) for i, c in enumerate(clear)})
            if j not in posed:  # its corridor collides
                continue
            hands, i = posed[j]
            exact = (hands, i, free.rotation[j, :, 0], opts.approach_distance)
            # The exact check (mostly KD-tree queries, which release the GIL) runs on a
            # background thread while this one tests the terms (mostly small numpy steps).
            pending = background(collision.verify_one, cs, *exact) if checks else None
            refused = next((t for t in checks if not t.holds(ctx, free, j)), None)
            if refused is not None:  # its exact check is left to finish unread
                ctx.add_count(f"{refused.name}_removed", 1)
                continue
            if pending.result() if pending else collision.verify_one(cs, *exact):
                accepted.append(j)
                gone |= suppressed_by(
                    free.translation, free.rotation, free.translation[j : j + 1],
                    free.rotation[j : j + 1],
                )  # fmt: skip
            else:
                ctx.add_count("verification_removed", 1)
        result = free.take(np.asarray(accepted, np.int64))
        result.collision_free[:] = True
        return result


def _tentative(free: GraspArray, candidates: np.ndarray) -> np.ndarray:
    """The first ``CHUNK`` of ``candidates`` (indices into ``free``, ascending, starting with
    the one the walk is at) that survive NMS among themselves if each is accepted: the grasps
    that may still be decided before a later acceptance could suppress them."""
    head = candidates[: 4 * CHUNK]
    t, R = free.translation[head], free.rotation[head]
    return head[greedy_keep(near_pairs(t, R, t, R), limit=CHUNK)]


def suppressed_by(t: np.ndarray, R: np.ndarray, kept_t, kept_R) -> np.ndarray:
    """(K,) bool: grasp k (t (K,3), R (K,3,3)) lies within the NMS radii of a kept grasp
    (kept_t (P,3), kept_R (P,3,3), P may be 0)."""
    kept_t, kept_R = np.asarray(kept_t).reshape(-1, 3), np.asarray(kept_R).reshape(-1, 3, 3)
    if len(kept_t) == 0 or len(t) == 0:
        return np.zeros(len(t), bool)
    return near_pairs(t, R, kept_t, kept_R).any(axis=1)
