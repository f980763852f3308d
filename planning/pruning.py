"""Work the exploit ranking can skip: seeds and cells whose score cannot reach ``min_score``.

The exploit ranking score of a cell with a decision model is ``p · w_c · w_a``: the model's
success probability p ≤ 1, the seed's centroid (lever-arm) weight w_c ≤ 1 and the cell's
antipodal weight w_a ≤ 1 (planner.centroid_weight, planner.antipodal_weight); cells below
``min_score`` τ are zeroed and never become candidates. So

* a seed with w_c < τ can never be a candidate: its representation and its decision-model
  forward pass are not needed (``hopeless_seeds``);
* a seed whose valid cells all have w_c · w_a < τ needs no forward pass (``model_rows``).

float32 rounding is monotonic, so fl(fl(p · w_c) · w_a) ≤ fl(w_c · w_a) ≤ w_c for p ≤ 1: the
bounds hold exactly, and skipping what they rule out changes no plan. The approach cone is
the third such test (a seed none of whose candidate views lies in the cone is dropped
whatever its scores): ``approach_test`` gives it to the representation.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def hopeless_seeds(weight: np.ndarray | None, tau: float) -> np.ndarray | None:
    """(M,) bool: seeds whose centroid weight ``weight`` (M,) float32 is below the score
    threshold ``tau`` (no cell of theirs can reach it); None when nothing is ruled out
    (no weight, or no threshold)."""
    if weight is None or tau <= 0:
        return None
    return np.asarray(weight, np.float32) < np.float32(tau)


def model_rows(valid: np.ndarray, ceiling: np.ndarray | None, tau: float) -> np.ndarray:
    """(M,A) bool: the (seed, angle) rows of valid cells ``valid`` (M,A,D,C) whose score ceiling
    ``ceiling`` (M,A,D) float32 (``score_ceiling``; None: no bound) reaches ``tau``: the rows a
    decision model's output can still matter on."""
    if ceiling is None or tau <= 0:
        return valid.any(axis=(2, 3))
    return (valid.any(axis=3) & (ceiling >= np.float32(tau))).any(axis=2)


def score_ceiling(
    weight: np.ndarray | None, antipodal: np.ndarray | None, shape: tuple[int, int, int]
) -> np.ndarray | None:
    """(M,A,D) float32 upper bound ``fl(w_c · w_a)`` on a cell's exploit score over its types,
    from the seeds' centroid weights ``weight`` (M,) and the cells' antipodal weights
    ``antipodal`` (M,A,D) (either None where that weight is off); None when both are off."""
    if weight is None and antipodal is None:
        return None
    w = np.ones(shape[0], np.float32) if weight is None else np.asarray(weight, np.float32)
    a = np.ones(shape, np.float32) if antipodal is None else np.asarray(antipodal, np.float32)
    return w[:, None, None] * a


def approach_test(
    up: np.ndarray | None, camera_position: np.ndarray, max_angle: float
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """The approach cone as a test ``(points (M,3), views (M,3)) -> (M,) bool`` (float32, cloud
    frame): the view lies within ``max_angle`` (rad) of straight down (world ``up`` known) or,
    without it, of the camera's viewing ray through the point (from ``camera_position``)."""
    cos_min = np.cos(max_angle) - 1e-6

    def ok(points: np.ndarray, views: np.ndarray) -> np.ndarray:
        if up is not None:
            ref = np.broadcast_to(-up.astype(np.float32), points.shape)
        else:
            ray = points - camera_position
            ref = ray / np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-9)
        return np.einsum("ij,ij->i", views, ref) >= cos_min

    return ok
