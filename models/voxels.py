"""Voxel grids over point clouds (N,3): cell keys, first point per cell, centroids.

A camera cloud spans a bounded box, so its cells are indexed densely (a counting pass, linear
time, instead of the sort ``np.unique`` needs); very large boxes fall back to the sort. The
passes are compiled (numba): as numpy code each was a separate pass over (N,3) temporaries,
and numpy reduces an (N,3) array along its long axis ~20x slower than one loop does.
Arithmetic is numpy's (cells are ``floor(p / voxel)`` in the points' own dtype, centroids
float64 sums in point order), so results are the same as the array code's.
"""

from __future__ import annotations

import numpy as np

from multigrasp.models.compiled import kernel

#: Largest voxel grid (cells) indexed densely; 16M int64 cells = 128 MB at most.
DENSE_VOXEL_LIMIT = 16_000_000


@kernel()
def _cells(points, voxel):  # pragma: no cover - compiled
    """(N,3) int64 cells ``floor(p / voxel)`` shifted to start at 0, and the grid's (3,) dims."""
    n = points.shape[0]
    cells = np.empty((n, 3), np.int64)
    lo = np.full(3, np.iinfo(np.int64).max, np.int64)
    hi = np.full(3, np.iinfo(np.int64).min, np.int64)
    for i in range(n):
        for k in range(3):
            c = np.int64(np.floor(points[i, k] / voxel))
            cells[i, k] = c
            lo[k] = min(lo[k], c)
            hi[k] = max(hi[k], c)
    for i in range(n):
        for k in range(3):
            cells[i, k] -= lo[k]
    return cells, hi - lo + 1


@kernel()
def _keys(cells, dims):  # pragma: no cover - compiled
    """(N,) int64 flat cell index of each point."""
    keys = np.empty(cells.shape[0], np.int64)
    for i in range(cells.shape[0]):
        keys[i] = (cells[i, 0] * dims[1] + cells[i, 1]) * dims[2] + cells[i, 2]
    return keys


@kernel()
def _first_dense(keys, n_cells):  # pragma: no cover - compiled
    """(P,) sorted indices of the first point of each occupied cell."""
    n = keys.shape[0]
    first = np.full(n_cells, n, np.int64)
    count = 0
    for i in range(n):
        if first[keys[i]] == n:
            first[keys[i]] = i
            count += 1
    out = np.empty(count, np.int64)
    m = 0
    for i in range(n):
        if first[keys[i]] == i:
            out[m] = i
            m += 1
    return out


@kernel()
def _centroids_dense(points, keys, n_cells):  # pragma: no cover - compiled
    """Centroids (P,3) float32 of the occupied cells in key order and each point's cell (N,)."""
    n = points.shape[0]
    lookup = np.zeros(n_cells, np.int64)
    for i in range(n):
        lookup[keys[i]] += 1
    occupied = 0
    for c in range(n_cells):
        if lookup[c]:
            lookup[c] = occupied + 1  # 1-based: 0 stays "empty" until here
            occupied += 1
    inverse = np.empty(n, np.int64)
    sums = np.zeros((occupied, 3), np.float64)
    counts = np.zeros(occupied, np.int64)
    for i in range(n):
        v = lookup[keys[i]] - 1
        inverse[i] = v
        counts[v] += 1
        for k in range(3):
            sums[v, k] += np.float64(points[i, k])
    out = np.empty((occupied, 3), np.float32)
    for v in range(occupied):
        for k in range(3):
            out[v, k] = np.float32(sums[v, k] / counts[v])
    return out, inverse


def _grid(points: np.ndarray, voxel: float) -> tuple[np.ndarray, int]:
    cells, dims = _cells(points, points.dtype.type(voxel))
    return _keys(cells, dims), int(np.prod(dims))


def first_per_voxel(points: np.ndarray, voxel: float) -> np.ndarray:
    """One representative point per occupied voxel: the first.

    Real points (not centroids) are kept so that extremes are not pulled inwards and a voxel
    straddling an edge keeps one face's normal instead of a blend.

    Args:
        points: (N,3) float32 or float64 metres, N ≥ 1.
        voxel: voxel edge, metres.

    Returns:
        (P,) int64 indices into ``points``, sorted, the first point of each voxel.
    """
    points = np.ascontiguousarray(points)
    keys, n_cells = _grid(points, voxel)
    if n_cells > DENSE_VOXEL_LIMIT:
        _, first = np.unique(keys, return_index=True)
        return np.sort(first)
    return _first_dense(keys, n_cells)


def voxel_centroids(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Voxel-grid downsampling that keeps the point → voxel map (Open3D's voxel_down_sample
    drops it, and the exact collision check needs it).

    Args:
        points: (N,3) float32 metres, N ≥ 1.
        voxel: voxel edge, metres.

    Returns:
        centroids (P,3) float32 of the occupied voxels in cell order, and each point's voxel
        (N,) int64 index into them.
    """
    points = np.ascontiguousarray(points, np.float32)
    keys, n_cells = _grid(points, voxel)
    if n_cells <= DENSE_VOXEL_LIMIT:
        return _centroids_dense(points, keys, n_cells)
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    sums = np.stack([np.bincount(inverse, weights=points[:, k]) for k in range(3)], axis=1)
    return (sums / counts[:, None]).astype(np.float32), inverse.astype(np.int64)


@kernel()
def _group(voxel_of, n_voxels):  # pragma: no cover - compiled
    starts = np.zeros(n_voxels + 1, np.int64)
    for i in range(voxel_of.shape[0]):
        starts[voxel_of[i] + 1] += 1
    for v in range(n_voxels):
        starts[v + 1] += starts[v]
    fill = starts[:-1].copy()
    order = np.empty(voxel_of.shape[0], np.int64)
    for i in range(voxel_of.shape[0]):
        v = voxel_of[i]
        order[fill[v]] = i
        fill[v] += 1
    return order, starts


def group_by_voxel(voxel_of: np.ndarray, n_voxels: int) -> tuple[np.ndarray, np.ndarray]:
    """Points grouped by voxel: a stable counting sort (linear time).

    Args:
        voxel_of: (N,) int64 voxel index of each point, in [0, n_voxels).
        n_voxels: number of voxels V.

    Returns:
        order (N,) int64 point indices, voxel by voxel, ascending within a voxel, and starts
        (V+1,) int64: voxel v's points are ``order[starts[v]:starts[v+1]]``.
    """
    return _group(np.ascontiguousarray(voxel_of, np.int64), int(n_voxels))


@kernel()
def _members(order, starts, voxels):  # pragma: no cover - compiled
    total = 0
    for v in voxels:
        total += starts[v + 1] - starts[v]
    out = np.empty(total, np.int64)
    n = 0
    for v in voxels:
        for k in range(starts[v], starts[v + 1]):
            out[n] = order[k]
            n += 1
    return out


def voxel_members(order: np.ndarray, starts: np.ndarray, voxels: np.ndarray) -> np.ndarray:
    """(R',) int64: the points of ``voxels`` (V',) int64 (each once), voxel by voxel in the
    given order, from the grouping ``group_by_voxel`` returns (order, starts)."""
    return _members(order, starts, np.ascontiguousarray(voxels, np.int64))
