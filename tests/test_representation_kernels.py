"""The representation's compiled kernels against their definition, computed point by point."""

from __future__ import annotations

import numpy as np
import pytest

from multigrasp.models.representation.base import DEPTHS, grasp_angles, view_axes
from multigrasp.models.representation.kernels import (
    NEUTRAL,
    POSITIONS,
    QSCALE,
    QZERO,
    contact_keys,
)
from multigrasp.models.voxels import first_per_voxel, group_by_voxel, voxel_centroids

X_MIN, HALF_HEIGHT = -0.01, 0.01


def _inputs(rng: np.random.Generator, c: int = 6, k: int = 150, v: int = 3):
    rel = rng.normal(0.0, 0.02, (c, k, 3)).astype(np.float32)
    rel[:, 0] = 0.0  # neighbour 0 is the seed
    # repeated coordinates make ties at the same quantised y, which the rule must break
    rel[:, 1] = rel[:, 2] * np.float32([0.5, 1.0, 1.0])
    pad = np.zeros((c, k), bool)
    pad[:, -8:] = rng.random((c, 8)) < 0.5
    frames = np.stack(view_axes(rng.normal(size=(c * v, 3))), axis=1).reshape(c, v, 3, 3)
    return rel, pad, frames.astype(np.float32)


def _reference(rel, pad, frames, angles, depths):
    """(C,V,2A,D) keys straight from the definition (``kernels.contact_keys``)."""
    c_n, k_n = pad.shape
    v_n, a_n, d_n = frames.shape[1], len(angles), len(depths)
    out = np.empty((c_n, v_n, 2 * a_n, d_n), np.int64)
    for c in range(c_n):
        for v in range(v_n):
            loc = np.array([[np.float32(r @ f) for f in frames[c, v]] for r in rel[c]], np.float32)
            for a, th in enumerate(angles):
                ca, sa = np.float32(np.cos(th)), np.float32(np.sin(th))
                y = ca * loc[:, 1] + sa * loc[:, 2]
                z = ca * loc[:, 2] - sa * loc[:, 1]
                q = np.floor(y * np.float32(QSCALE) + np.float32(QZERO + 0.5)).astype(np.int64)
                for j, depth in enumerate(depths):
                    slab = ~pad[c] & (loc[:, 0] >= np.float32(X_MIN)) & (loc[:, 0] <= depth)
                    inside = slab & (np.abs(z) <= np.float32(HALF_HEIGHT))
                    # (quantised y, x) ordered; outside points and an empty slab stand for the
                    # neutral key, which sorts before every point at y = 0
                    cands = [(q[i] - QZERO, loc[i, 0], i) for i in np.flatnonzero(inside)]
                    if (slab & ~inside).any() or not slab.any():
                        cands.append((0, -np.inf, 0))
                    top = max(cands, key=lambda t: (t[0], t[1]))
                    bot = min(cands, key=lambda t: (t[0], t[1]))
                    for t, (qq, _, slot) in ((a, top), (a_n + a, bot)):
                        out[c, v, t, j] = (qq + QZERO) * POSITIONS + slot
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_contact_keys_are_the_extreme_slab_points(seed):
    rng = np.random.default_rng(seed)
    rel, pad, frames = _inputs(rng)
    angles = grasp_angles(6)
    c, k = pad.shape
    v = frames.shape[1]
    kc = np.empty((c, v, 12, len(DEPTHS)), np.int32)
    xs, ys, zs = (np.empty((c, v, k), np.float32) for _ in range(3))
    contact_keys(
        rel,
        pad,
        frames,
        np.cos(angles.astype(np.float64)).astype(np.float32),
        np.sin(angles.astype(np.float64)).astype(np.float32),
        DEPTHS,
        np.float32(X_MIN),
        np.float32(HALF_HEIGHT),
        kc,
        xs,
        ys,
        zs,
    )
    ref = _reference(rel, pad, frames, angles, DEPTHS)
    # the key's neighbour matters only where the extreme is not the neutral one
    np.testing.assert_array_equal(kc // POSITIONS, ref // POSITIONS)
    real = kc != NEUTRAL
    np.testing.assert_array_equal(kc[real], ref[real])
    # the +y extreme never lies below the seed's side nor the -y one above it
    assert (kc[:, :, :6] // POSITIONS >= QZERO).all()
    assert (kc[:, :, 6:] // POSITIONS <= QZERO).all()
    # and the slab grows with depth
    assert (np.diff(kc[:, :, :6] // POSITIONS, axis=-1) >= 0).all()
    assert (np.diff(kc[:, :, 6:] // POSITIONS, axis=-1) <= 0).all()
    np.testing.assert_allclose(xs, np.einsum("ckj,cvij->cvki", rel, frames)[..., 0], atol=1e-6)


def test_kernels_compile_without_a_writable_cache(monkeypatch):
    # numba refuses cache=True at decoration when it can write nowhere (a read-only image
    # without NUMBA_CACHE_DIR); the kernel is then compiled in memory instead
    import numba

    from multigrasp.models import compiled

    real = numba.njit

    def no_locator(*args, cache=False, **kwargs):
        if cache:
            raise RuntimeError("cannot cache function 'f': no locator available for file 'x'")
        return real(*args, **kwargs)

    monkeypatch.setattr(compiled.numba, "njit", no_locator)

    @compiled.kernel("int64(int64)")
    def plus_one(x):
        return x + 1

    assert plus_one(41) == 42


def test_voxel_passes_match_their_array_definitions():
    rng = np.random.default_rng(5)
    pts = rng.uniform(-0.1, 0.1, (4000, 3)).astype(np.float32)
    cells = np.floor(pts / np.float32(0.01)).astype(np.int64)
    _, first, inverse = np.unique(cells, axis=0, return_index=True, return_inverse=True)
    np.testing.assert_array_equal(first_per_voxel(pts, 0.01), np.sort(first))
    centroids, voxel_of = voxel_centroids(pts, 0.01)
    np.testing.assert_array_equal(voxel_of, inverse.reshape(-1))
    for v in (0, len(centroids) // 2, len(centroids) - 1):
        np.testing.assert_allclose(centroids[v], pts[voxel_of == v].mean(axis=0), atol=1e-7)
    order, starts = group_by_voxel(voxel_of, len(centroids))
    np.testing.assert_array_equal(order, np.argsort(voxel_of, kind="stable"))
    np.testing.assert_array_equal(np.diff(starts), np.bincount(voxel_of))
