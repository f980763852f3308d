"""Per-cell scores before ranking: which cells (seed m, angle a, depth d, type c) a hand can
take, and how the decision model (or, without one, the antipodal prior) rates them.

Arrays in, arrays out: representation scores and widths (M,A,D), cell scores (M,A,D,C) in
[0, 1], 0 where a cell is not a candidate.
"""

from __future__ import annotations

import numpy as np

from multigrasp.hands.feasibility import FeasibilityTable
from multigrasp.hands.hand import Hand
from multigrasp.models.features import (
    in_grasp_frames,
    model_inputs,
    nearest_offsets,
    needs_points,
)
from multigrasp.models.representation.base import Representation, grasp_rotation
from multigrasp.planning.preprocess import SceneCloud
from multigrasp.planning.pruning import approach_test, model_rows

#: Relative score given up per depth index short of the deepest under the antipodal prior:
#: a tie-break, far below any real score step, that keeps scores in [0, 1].
DEPTH_TIE_BREAK = 1e-4


def seeds_with_cells(cells: np.ndarray) -> int:
    """How many seeds (rows of (M,...) scores or masks) have a cell > 0 (or True)."""
    if len(cells) == 0:
        return 0
    flat = cells.reshape(len(cells), -1)
    return int(np.count_nonzero((flat if flat.dtype == bool else flat > 0).any(axis=1)))


def in_approach_cone(scene: SceneCloud, rep: Representation, max_angle: float) -> np.ndarray:
    """(M,) bool: the seed's approach lies within max_angle (rad) of straight down (world
    gravity when the camera pose is known) or, without a pose, of the camera's viewing ray:
    the directions an arm above the scene reaches without dragging its wrist over the table.
    """
    return approach_test(scene.up, scene.camera_position, max_angle)(rep.points, rep.views)


def valid_cells(
    rep: Representation, allowed: np.ndarray, seed_ok: np.ndarray, table: FeasibilityTable
) -> np.ndarray:
    """(M,A,D,C) bool: the parallel grasp is feasible (score > 0), the type is allowed
    (``allowed`` (C,)), the seed's approach is inside the cone (``seed_ok`` (M,)) and the hand
    can pre-shape that type at that width and depth (``table``)."""
    valid = (rep.scores > 0)[..., None] & allowed[None, None, None, :]
    valid &= seed_ok[:, None, None, None]
    valid &= table.feasible_at_depths(rep.widths, rep.depths)
    return valid


def ranked_cells(
    rep: Representation,
    hand: Hand,
    valid: np.ndarray,
    decision,
    raw_points,
    ceiling: np.ndarray | None = None,
    tau: float = 0.0,
) -> np.ndarray:
    """(M,A,D,C) exploit scores of the ``valid`` cells: the decision model's success
    probability, or without a model the antipodal prior (``type_prior``); 0 elsewhere.
    raw_points (R,3): the observed cloud, for a decision model that reads raw neighbourhoods
    (the shipped Inspire model) instead of the representation, or its
    ``features.neighbour_cloud`` when already built. ceiling (M,A,D), tau: the
    ranking's score bound and cut (``pruning.model_rows``): the model runs only on the rows
    whose cells can reach tau (the others are left 0, which the cut would make them)."""
    M, A, D = rep.scores.shape
    C = len(hand.grasp_types)
    if M == 0:
        return np.zeros((0, A, D, C), np.float32)
    if decision is None:
        d_idx = np.broadcast_to(np.arange(D)[None, None, :], (M, A, D))
        score = rep.scores[..., None] * type_prior(hand, rep.widths, d_idx, D)
        # Ties (saturated scores) go to the deeper cell: more of the fingers holds the object.
        score = score * (1.0 - DEPTH_TIE_BREAK * (D - 1 - d_idx))[..., None]
        return np.where(valid, score, 0.0).astype(np.float32)
    needed = model_rows(valid, ceiling, tau)  # (M,A): rows of cells the ranking can use
    rows = np.flatnonzero(needed.any(axis=1))  # seeds worth a forward pass
    score = np.zeros((M, A, D, C), np.float32)  # the other rows stay 0
    if len(rows):
        inputs = decision_input(decision, rep, hand, raw_points, rows)
        p = decision.predict(inputs, needed=needed[rows])
        score[rows] = np.where(valid[rows], p, np.float32(0.0))
    return score


def explore_cells(valid: np.ndarray, scores: np.ndarray, types: np.ndarray, rng) -> np.ndarray:
    """(M,A,D,C) explore-mode scores: per seed, the drawn type ``types`` (M,) (-1: none) at
    its best cell by antipodal score ``scores`` (M,A,D), scored by it; 0 elsewhere.

    Scores saturate at 1 on many cells of a seed, so ties are broken at random: a first-index
    argmax would always pick angle 0 at the shallowest depth. Among tied cells the deepest
    depth goes first (as in exploit): more finger holds."""
    M, A, D, C = valid.shape
    m = np.arange(M)
    cand = np.where(valid[m, :, :, np.maximum(types, 0)] & (types >= 0)[:, None, None], scores, 0.0)
    best = cand.reshape(M, -1).max(axis=1)
    tied = (cand >= best[:, None, None] - 1e-6) & (cand > 0)
    deepest = np.where(tied, np.arange(D)[None, None, :], -1).max(axis=(1, 2))
    tied &= np.arange(D)[None, None, :] == deepest[:, None, None]
    pick = np.where(tied, rng.random(cand.shape), -1.0).reshape(M, -1).argmax(axis=1)
    a, d = np.unravel_index(pick, (A, D))
    out = np.zeros((M, A, D, C), np.float32)
    out[m, a, d, np.maximum(types, 0)] = cand[m, a, d]
    return out


def uncertain_types(
    decision, rep: Representation, hand: Hand, raw_points: np.ndarray, valid: np.ndarray, rng
) -> np.ndarray:
    """(M,) int: per seed, a grasp type drawn in proportion to the decision model's
    uncertainty p·(1-p) at that type's best cell (highest antipodal score, then the deepest);
    -1 where no type has a valid cell. Active data collection: trials go where the model
    cannot yet tell success from failure, not where it is already sure."""
    M, A, D, C = valid.shape
    needed = valid.any(axis=(2, 3))  # (M,A)
    rows = np.flatnonzero(needed.any(axis=1))
    types = np.full(M, -1, np.int64)
    if len(rows) == 0:
        return types
    p = decision.predict(decision_input(decision, rep, hand, raw_points, rows), needed=needed[rows])
    v = valid[rows]  # (R,A,D,C)
    # best cell per type: antipodal score first, the deeper depth on ties
    key = np.where(v, rep.scores[rows][..., None] + 1e-3 * np.arange(D)[None, None, :, None], -1)
    flat = key.reshape(len(rows), A * D, C).argmax(axis=1)  # (R,C)
    a, d = np.divmod(flat, D)
    r = np.arange(len(rows))[:, None]
    c = np.arange(C)[None, :]
    prob = p[r, a, d, c].astype(np.float64)
    w = np.where(v.any(axis=(1, 2)), prob * (1.0 - prob), 0.0)  # (R,C)
    total = w.sum(axis=1)
    cdf = np.cumsum(w, axis=1) / np.where(total > 0, total, 1.0)[:, None]
    drawn = np.minimum((cdf < rng.random((len(rows), 1))).sum(axis=1), C - 1)
    types[rows] = np.where(total > 0, drawn, -1)
    return types


def decision_input(
    decision,
    rep: Representation,
    hand: Hand,
    raw_points,
    rows: np.ndarray,
):
    """What the decision model reads for the seeds ``rows`` (R,): their representation
    features (R,A,D,2), for a ``"points"`` model their raw neighbourhoods (R,K,3) in their
    angle-0 grasp frames, for a ``"both"`` model the two joined (``features.joint_inputs``).
    raw_points: (R,3) m, or their ``features.neighbour_cloud``."""
    features = rep.features()[rows]
    if not needs_points(decision.input):
        return features
    frames = grasp_rotation(rep.views[rows], np.zeros(len(rows), np.float32))
    local = in_grasp_frames(nearest_offsets(raw_points, rep.points[rows]), frames, hand.max_width)
    return model_inputs(decision.input, features, local)


def type_prior(hand: Hand, widths: np.ndarray, depth_index: np.ndarray, num_depths: int):
    """The documented rule that picks a grasp type before a decision model exists.

    widths (…) m, depth_index (…) int → (…, C) weights in (0,1]. More opposing fingers for
    wider grasps (one per ~2.5 cm of width: < 3 cm pinch, < 5 cm tripod, < 7 cm thumb + 3,
    else thumb + 4), and a shallower wrap for deeper grasps (depth index mapped linearly and
    inversely onto the wrap levels): a wrap type holds its palm a fixed distance behind the
    contacts, so only at shallow depths does the palm stay clear of the object, while
    fingertips reach deep. Each step away from that type costs 5 %, so collision can fall back
    on a neighbouring type.
    """
    n_fingers = np.array([len(t.fingers) - 1 for t in hand.grasp_types], np.float32)
    wrap = np.array([t.wrap for t in hand.grasp_types], np.float32)
    want_f = np.clip(np.searchsorted([0.03, 0.05, 0.07], widths, side="right") + 1, 1, None)
    want_f = np.minimum(want_f, n_fingers.max())
    want_w = wrap.max() - np.rint(depth_index * wrap.max() / max(num_depths - 1, 1))
    dist = np.abs(n_fingers - want_f[..., None]) + np.abs(wrap - want_w[..., None])
    return (1.0 - 0.05 * dist).astype(np.float32)
