"""A hand's pre-shape feasibility table: which (type, width, depth) it can take.

Candidate selection looks cells up here so it never spends its budget on cells the hand
cannot pre-shape. Built once per hand (the planner caches it).
"""

from __future__ import annotations

import numpy as np

from multigrasp.hands.hand import Hand


class FeasibilityTable:
    """Which (type, width, depth) a hand can pre-shape, as a lookup table.

    Built from `Hand.grasp_configuration` on a 1 mm width grid: for each type and width bin,
    the deepest feasible depth (m), -inf where the width is unreachable.
    """

    STEP = 0.001

    def __init__(self, hand: Hand):
        C = len(hand.grasp_types)
        widths = np.arange(0.0, hand.max_width + 2 * self.STEP, self.STEP)
        c = np.repeat(np.arange(C), len(widths))
        w = np.tile(widths, C)
        cfg = hand.grasp_configuration(c, w, np.zeros_like(w))
        depth = getattr(cfg, "max_depth", None)
        depth = np.full(len(w), np.inf) if depth is None else np.asarray(depth, np.float64)
        self.max_depth = np.where(cfg.feasible, depth, -np.inf).reshape(C, len(widths))

    def feasible(self, widths: np.ndarray, depths: np.ndarray) -> np.ndarray:
        """widths (...,) m and depths (...,) m → (..., C) bool. Widths round up to the next
        bin, like the hand's own table, so a feasible cell stays feasible."""
        return self.max_depth.T[self._bins(widths)] >= depths[..., None] + 1e-6

    def feasible_at_depths(self, widths: np.ndarray, depths: np.ndarray) -> np.ndarray:
        """``feasible(widths, depths broadcast along the last axis)`` for widths (..., D) m and
        the D depths (D,) m of a representation's depth axis → (..., D, C) bool. Compares
        once per (width bin, depth) and gathers booleans: a fraction of the memory traffic of
        gathering the depth table for every cell."""
        table = self.max_depth.T[:, None, :] >= (depths + 1e-6)[None, :, None]  # (W,D,C)
        return table[self._bins(widths), np.arange(len(depths))]

    def _bins(self, widths: np.ndarray) -> np.ndarray:
        return np.clip(
            np.ceil(widths / self.STEP - 1e-6).astype(np.int64), 0, self.max_depth.shape[1] - 1
        )
