"""From cell scores to candidate grasps: the best cells per part, then one multi-finger grasp
per cell (docs/design.md §3: it shares R, t, w with the parallel grasp (m, a, d); the type c
sets the wrist offset and the postures). Cloud frame, metres.
"""

from __future__ import annotations

import numpy as np

from multigrasp.hands.hand import Hand
from multigrasp.models.representation.base import Representation, grasp_rotation
from multigrasp.planning.context import Part
from multigrasp.planning.grasps import GraspArray, frame_pose

#: Cells per seed the second collision pass may take (the first takes candidates_per_seed).
SECOND_PASS_PER_SEED = 8


def top_cells(scores: np.ndarray, k: int, part_index: int, per_seed: int) -> np.ndarray:
    """(K',5) int rows [part, m, a, d, c] of the k best positive cells of ``scores``
    (M,A,D,C), at most `per_seed` from any one seed.

    Without the cap the best few seeds fill the budget with near-identical grasps (a seed
    scores ~1 at many angles, depths and types), and one badly placed seed fails them all.
    """
    M = scores.shape[0]
    if M == 0:
        return np.zeros((0, 5), np.int64)
    flat = scores.reshape(M, -1)
    p = min(per_seed, flat.shape[1])
    best = np.argpartition(-flat, p - 1, axis=1)[:, :p]  # (M,p) cell indices per seed
    m = np.repeat(np.arange(M), p)
    cell = best.reshape(-1)
    val = flat[m, cell]
    keep = np.flatnonzero(val > 0)
    if len(keep) > k:
        keep = keep[np.argpartition(-val[keep], k - 1)[:k]]
    a, d, c = np.unravel_index(cell[keep], scores.shape[1:])
    return np.stack([np.full_like(a, part_index), m[keep], a, d, c], axis=1)


def next_cells(
    scores: list[np.ndarray], cells: list[np.ndarray], k: int, per_seed: int
) -> list[np.ndarray]:
    """Per part, the next best cells (rows [part, m, a, d, c]) after the first pass's
    ``cells``: up to max(``SECOND_PASS_PER_SEED``, per_seed) per seed, ``k`` in all."""
    out = []
    for i, (s, c) in enumerate(zip(scores, cells, strict=True)):
        rest = s.copy()
        rest[c[:, 1], c[:, 2], c[:, 3], c[:, 4]] = 0.0
        out.append(top_cells(rest, k, i, max(SECOND_PASS_PER_SEED, per_seed)))
    return out


def build(
    parts: list[Part],
    cells: list[np.ndarray],
    scores: list[np.ndarray],
    hand: Hand,
    approach_distance: float,
) -> GraspArray:
    """Multi-finger grasps for the selected cells, infeasible widths dropped.

    cells: per part (K,5) rows [part, m, a, d, c]; scores: per part (M,A,D,C) cell scores;
    approach_distance (m): the pre-grasp's stand-off along the approach.
    """
    out = []
    for part, cell, score in zip(parts, cells, scores, strict=True):
        if len(cell) == 0:
            continue
        _, m, a, d, c = cell.T
        rep = part.rep
        # only the cells taken: (M,A) rotations of every seed would be 20x the work
        R = (part.back @ grasp_rotation(rep.views[m], rep.angles[a])).astype(np.float32)
        width = rep.widths[m, a, d]
        cfg = hand.grasp_configuration(c, width, rep.depths[d])
        wrist = frame_pose(R, rep.points[m]) @ cfg.wrist_in_grasp
        pre = wrist.copy()
        pre[:, :3, 3] -= approach_distance * R[:, :, 0]
        g = GraspArray(
            score=score[m, a, d, c],
            antipodal_score=rep.scores[m, a, d],
            type_index=c,
            angle_index=a,
            depth_index=d,
            seed=m,
            width=width,
            depth=rep.depths[d].astype(np.float32),
            rotation=R,
            translation=rep.points[m],
            wrist=wrist,
            pregrasp=pre,
            q_preshape=cfg.q_preshape,
            q_grasp=cfg.q_grasp,
            collision_free=np.zeros(len(m), bool),
            features=rep.features()[m],
            contact_width=np.full(len(m), np.nan, np.float32),
        )
        out.append(g.take(np.asarray(cfg.feasible, bool)))
    if not out:
        return empty(hand, parts[0].rep)
    return GraspArray.concatenate(out)


def best(grasps: GraspArray, k: int) -> GraspArray:
    """The ``k`` best-scored grasps, best first (stable)."""
    return grasps.sorted().take(np.arange(min(len(grasps), k)))


def empty(hand: Hand, rep: Representation) -> GraspArray:
    """A GraspArray with no rows but the right trailing shapes."""
    J = len(hand.joint_names)
    A, D = rep.scores.shape[1:]
    f32, i64 = np.float32, np.int64
    return GraspArray(
        score=np.zeros(0, f32),
        antipodal_score=np.zeros(0, f32),
        type_index=np.zeros(0, i64),
        angle_index=np.zeros(0, i64),
        depth_index=np.zeros(0, i64),
        seed=np.zeros(0, i64),
        width=np.zeros(0, f32),
        depth=np.zeros(0, f32),
        rotation=np.zeros((0, 3, 3), f32),
        translation=np.zeros((0, 3), f32),
        wrist=np.zeros((0, 4, 4)),
        pregrasp=np.zeros((0, 4, 4)),
        q_preshape=np.zeros((0, J), f32),
        q_grasp=np.zeros((0, J), f32),
        collision_free=np.zeros(0, bool),
        features=np.zeros((0, A, D, 2), f32),
        contact_width=np.zeros(0, f32),
    )
