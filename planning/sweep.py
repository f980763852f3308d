"""Sphere covers against observed points, compiled (numba) and holding no GIL: whether a
hand's cover, at one pose or swept along its approach, holds an obstacle voxel
(``sweeps_hit``: the final-pose and corridor checks of ``collision.covers_collide``), and
which raw points an exact check must test (``points_in_sweep``: ``collision.verify_one``).

A sphere (c, r) moved by the shifts t·s (t in [0, 1], s the last shift) sweeps the capsule of
radius r around the segment c → c + s, so a point outside every capsule is outside the cover
at every step; runs of ``GROUP`` spheres are bounded in turn, so a point outside a run's
capsule skips its members. ``sweeps_hit`` looks per run only at the points in the x range of
its capsule (the points sorted along x once per scene, ``by_x``) and stops at the first one
inside. ``points_in_sweep`` culls the voxel centroids by the sweep's bounding box and the
capsules grown by a voxel's reach (a raw point lies within one voxel diagonal of its voxel's
centroid), then the raw points of the voxels left, above the support plane's keep-out, by the
capsules and each step's spheres: exactly the set of raw points inside some step's sphere
that the KD-tree queries it replaced returned; only the order differs.

All arrays are in the cloud frame, metres.
"""

from __future__ import annotations

import numpy as np

from multigrasp.models.compiled import kernel
from multigrasp.planning.preprocess import SceneCloud

#: Added to the capsules' radii (m): rounding must never cull a point the steps would hold.
_SLACK = 1e-7
#: Spheres per bounding group in the cull.
GROUP = 4


@kernel()
def _capsule_d2(p0, p1, p2, c, end, length2):  # pragma: no cover - compiled
    """Squared distance from point (p0, p1, p2) to the segment c → c + end."""
    d0, d1, d2 = p0 - c[0], p1 - c[1], p2 - c[2]
    t = 0.0
    if length2 > 0.0:
        t = min(max((d0 * end[0] + d1 * end[1] + d2 * end[2]) / length2, 0.0), 1.0)
    e0, e1, e2 = d0 - t * end[0], d1 - t * end[1], d2 - t * end[2]
    return e0 * e0 + e1 * e1 + e2 * e2


@kernel()
def _sweep(centers, radii, shifts, grow):  # pragma: no cover - compiled
    """The sweep's geometry: the first step's centres (S,3), the travel (3,) and its squared
    length, the bounding box (lo, hi) of every capsule grown by ``grow``, and the bounding
    spheres of runs of GROUP spheres (centres (G,3), radii (G,)); a cover is built primitive
    by primitive, so a run is compact and a point outside a run's capsule skips its members."""
    S, T = len(radii), len(shifts)
    start = centers + shifts[0]
    end = shifts[T - 1] - shifts[0]
    length2 = end[0] * end[0] + end[1] * end[1] + end[2] * end[2]
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for s in range(S):
        for k in range(3):
            a, b = start[s, k], start[s, k] + end[k]
            lo[k] = min(lo[k], min(a, b) - radii[s] - grow)
            hi[k] = max(hi[k], max(a, b) + radii[s] + grow)
    n_groups = (S + GROUP - 1) // GROUP
    mid = np.zeros((n_groups, 3))
    bound = np.zeros(n_groups)
    for g in range(n_groups):
        first, last = g * GROUP, min(S, (g + 1) * GROUP)
        for s in range(first, last):
            for k in range(3):
                mid[g, k] += start[s, k] / (last - first)
        for s in range(first, last):
            e0, e1, e2 = start[s, 0] - mid[g, 0], start[s, 1] - mid[g, 1], start[s, 2] - mid[g, 2]
            bound[g] = max(bound[g], np.sqrt(e0 * e0 + e1 * e1 + e2 * e2) + radii[s] + _SLACK)
    return start, end, length2, lo, hi, mid, bound


@kernel()
def _hit_group(
    p0, p1, p2, g, centers, radii, shifts, grow, strict, start, end, length2
):  # pragma: no cover - compiled
    """Point (p0, p1, p2) lies within ``grow`` of some sphere of run g at some step (``grow``
    > 0: the capsules alone decide, a superset), or inside some step's sphere of run g
    (``grow`` 0; ``strict``: closer than the radius, else at most the radius)."""
    for s in range(g * GROUP, min(len(radii), (g + 1) * GROUP)):
        rs = radii[s] + grow + _SLACK
        if _capsule_d2(p0, p1, p2, start[s], end, length2) > rs * rs:
            continue
        if grow > 0.0:
            return True
        r2 = radii[s] * radii[s]
        for t in range(len(shifts)):
            e0 = p0 - (centers[s, 0] + shifts[t, 0])
            e1 = p1 - (centers[s, 1] + shifts[t, 1])
            e2 = p2 - (centers[s, 2] + shifts[t, 2])
            d2 = e0 * e0 + e1 * e1 + e2 * e2
            if d2 < r2 or (d2 == r2 and not strict):
                return True
    return False


@kernel()
def _hit(
    p0, p1, p2, centers, radii, shifts, grow, strict, start, end, length2, mid, bound
):  # pragma: no cover - compiled
    """``_hit_group`` for some run, culled by the runs' bounding capsules."""
    for g in range(len(bound)):
        rg = bound[g] + grow
        if _capsule_d2(p0, p1, p2, mid[g], end, length2) > rg * rg:
            continue
        if _hit_group(p0, p1, p2, g, centers, radii, shifts, grow, strict, start, end, length2):
            return True
    return False


@kernel()
def _points_in_sweep(
    voxels, order, starts, raw, centers, radii, shifts, reach, normal, offset, clearance
):  # pragma: no cover - compiled; tested against the KD-tree definition
    grow = reach + _SLACK
    start, end, length2, lo, hi, mid, bound = _sweep(centers, radii, shifts, grow)
    near = np.empty(len(voxels), np.int64)
    n_near = 0
    for v in range(len(voxels)):
        p0, p1, p2 = np.float64(voxels[v, 0]), np.float64(voxels[v, 1]), np.float64(voxels[v, 2])
        if p0 < lo[0] or p0 > hi[0] or p1 < lo[1] or p1 > hi[1] or p2 < lo[2] or p2 > hi[2]:
            continue
        if _hit(p0, p1, p2, centers, radii, shifts, grow, False, start, end, length2, mid, bound):
            near[n_near] = v
            n_near += 1
    total = 0
    for j in range(n_near):
        total += starts[near[j] + 1] - starts[near[j]]
    out = np.empty(total, np.int64)
    n_out = 0
    for j in range(n_near):
        for m in range(starts[near[j]], starts[near[j] + 1]):
            i = order[m]
            q0, q1, q2 = raw[i, 0], raw[i, 1], raw[i, 2]
            # the same float32 height the plane test of the array version computed
            if len(normal) and not (q0 * normal[0] + q1 * normal[1] + q2 * normal[2] + offset
                                    > clearance):  # fmt: skip
                continue
            p0, p1, p2 = np.float64(q0), np.float64(q1), np.float64(q2)
            if _hit(p0, p1, p2, centers, radii, shifts, 0.0, False, start, end, length2, mid,
                    bound):  # fmt: skip
                out[n_out] = i
                n_out += 1
    return out[:n_out]


@kernel()
def _sweeps_hit(points, xs, centers, radii, shifts):  # pragma: no cover - compiled
    """points (N,3) float32 sorted by x, xs (N,) float64 their x: per cover, per run, only the
    points in the x range of the run's capsule are looked at (a binary search), then its box,
    its capsule and its members."""
    K = centers.shape[0]
    out = np.zeros(K, np.bool_)
    for k in range(K):
        start, end, length2, lo, hi, mid, bound = _sweep(centers[k], radii, shifts[k], 0.0)
        for g in range(len(bound)):
            box_lo = np.minimum(mid[g], mid[g] + end) - bound[g]
            box_hi = np.maximum(mid[g], mid[g] + end) + bound[g]
            first = np.searchsorted(xs, box_lo[0], "left")
            last = np.searchsorted(xs, box_hi[0], "right")
            for v in range(first, last):
                p1, p2 = np.float64(points[v, 1]), np.float64(points[v, 2])
                if p1 < box_lo[1] or p1 > box_hi[1] or p2 < box_lo[2] or p2 > box_hi[2]:
                    continue
                p0 = xs[v]
                if _capsule_d2(p0, p1, p2, mid[g], end, length2) > bound[g] * bound[g]:
                    continue
                if _hit_group(p0, p1, p2, g, centers[k], radii, shifts[k], 0.0, True, start,
                              end, length2):  # fmt: skip
                    out[k] = True
                    break
            if out[k]:
                break
    return out


def points_in_sweep(
    scene: SceneCloud,
    centers: np.ndarray,
    radii: np.ndarray,
    shifts: np.ndarray,
    plane: np.ndarray | None = None,
    clearance: float = 0.0,
) -> np.ndarray:
    """(P,) int64 indices into ``scene.raw_points`` of the raw points inside some sphere
    (centre + shift, radius: distance at most the radius) of the cover centers (S,3), radii
    (S,) at some step shifts (T,3) (T ≥ 1, evenly spaced along one line), each once; with a
    ``plane`` (4,), only the points more than ``clearance`` (m) above it (the ones below are
    the table's own noise)."""
    order, starts = scene.raw_order()
    if plane is None:
        normal, offset = np.zeros(0, np.float32), np.float32(0.0)
    else:
        normal, offset = plane[:3].astype(np.float32), np.float32(plane[3])
    return _points_in_sweep(
        np.ascontiguousarray(scene.points, np.float32),
        order,
        starts,
        np.ascontiguousarray(scene.raw_points, np.float32),
        np.ascontiguousarray(centers, np.float64).reshape(-1, 3),
        np.ascontiguousarray(radii, np.float64).reshape(-1),
        np.ascontiguousarray(shifts, np.float64).reshape(-1, 3),
        float(np.sqrt(3) * scene.voxel_size),
        normal,
        offset,
        np.float32(clearance),
    )


def by_x(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(points (N,3) float32 sorted by x, their x (N,) float64): what :func:`sweeps_hit`
    searches, built once per scene."""
    points = np.asarray(points, np.float32).reshape(-1, 3)
    order = np.argsort(points[:, 0], kind="stable")
    sorted_points = np.ascontiguousarray(points[order])
    return sorted_points, sorted_points[:, 0].astype(np.float64)


def sweeps_hit(
    points: tuple[np.ndarray, np.ndarray],
    centers: np.ndarray,
    radii: np.ndarray,
    shifts: np.ndarray | None = None,
) -> np.ndarray:
    """(K,) bool: some point lies strictly inside some sphere of cover k, centers (K,S,3) and
    radii (S,), at some step shifts[k] (K,T,3) (evenly spaced along one line per cover,
    T ≥ 1; None: the covers where they are). ``points``: :func:`by_x` of the (N,3) points."""
    centers = np.asarray(centers, np.float64)
    if shifts is None:
        shifts = np.zeros((centers.shape[0], 1, 3))
    if centers.shape[0] == 0 or len(points[0]) == 0:
        return np.zeros(centers.shape[0], bool)
    return _sweeps_hit(
        points[0],
        points[1],
        np.ascontiguousarray(centers),
        np.ascontiguousarray(radii, np.float64).reshape(-1),
        np.ascontiguousarray(shifts, np.float64),
    )
