"""Small array helpers for voxel grids over point clouds (N,3), shared by preprocessing and the
representations.

numpy reduces an (N,3) array along its long axis (``a.min(axis=0)``, ``a.any(axis=1)``) about
20x slower than it reduces each column on its own, and a camera cloud has 300k rows: these
helpers reduce column by column, with the same results.
"""

from __future__ import annotations

import numpy as np

#: Largest voxel grid (cells) indexed densely; 16M int64 cells = 128 MB at most.
DENSE_VOXEL_LIMIT = 16_000_000


def column_min(a: np.ndarray) -> np.ndarray:
    """(C,) minimum of each column of a (N,C) array (N ≥ 1), in its dtype."""
    return np.array([a[:, k].min() for k in range(a.shape[1])], a.dtype)


def column_max(a: np.ndarray) -> np.ndarray:
    """(C,) maximum of each column of a (N,C) array (N ≥ 1), in its dtype."""
    return np.array([a[:, k].max() for k in range(a.shape[1])], a.dtype)
