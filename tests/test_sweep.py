"""The compiled sweeps and contact check against their array definitions (the KD-tree
queries and numpy passes they replaced), on random scenes, covers and grasps."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from multigrasp.hands import get_hand
from multigrasp.models.representation.analytic import (
    OUTLINE_BIN,
    OUTLINE_HALF_WINDOW,
    OUTLINE_MIN_BINS,
    RUNS_ON,
    RUNS_ON_POINTS,
    RUNS_ON_TOLERANCE,
    contact_friction,
)
from multigrasp.models.voxels import group_by_voxel, voxel_members
from multigrasp.planning.preprocess import preprocess
from multigrasp.planning.sweep import by_x, points_in_sweep, sweeps_hit


def _scene(seed: int):
    """A table with a few boxes and balls, preprocessed (voxels, raw points, plane)."""
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.linspace(-0.2, 0.2, 160), np.linspace(-0.2, 0.2, 160))
    parts = [np.stack([u.ravel(), v.ravel(), np.full(u.size, 0.6)], 1)]
    for _ in range(4):
        c = rng.uniform([-0.12, -0.12, 0.5], [0.12, 0.12, 0.58])
        parts.append(c + rng.normal(size=(1500, 3)) * rng.uniform(0.005, 0.03, 3))
    return preprocess(np.concatenate(parts).astype(np.float32))


def _cover(rng, scene, n_spheres=40, lift=0.03):
    """Sphere centres (S,3) float32 in runs of four around a point ``lift`` (m) above a scene
    point, radii (S,)."""
    base = scene.points[rng.integers(len(scene.points))] + [0, 0, -lift]
    runs = base + rng.normal(size=(n_spheres // 4, 1, 3)) * 0.04
    centers = (runs + rng.normal(size=(n_spheres // 4, 4, 3)) * 0.008).reshape(-1, 3)
    return centers.astype(np.float32), rng.uniform(0.004, 0.015, n_spheres).astype(np.float32)


def _shifts(rng, n_steps: int) -> np.ndarray:
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    offsets = np.linspace(0.0, rng.uniform(0.0, 0.1), n_steps + 1)
    return -offsets[:, None] * direction[None]


def _in_spheres_by_tree(points, centers, radii) -> np.ndarray:
    """The definition: points at most a radius from some centre, by KD-tree ball queries."""
    lists = cKDTree(points).query_ball_point(centers, radii)
    return np.unique(np.concatenate([np.asarray(v, np.int64) for v in lists] + [[]])).astype(int)


@pytest.mark.parametrize("seed", range(6))
def test_points_in_sweep_is_the_raw_points_inside_some_step(seed):
    scene = _scene(seed)
    rng = np.random.default_rng(100 + seed)
    for trial in range(8):
        centers, radii = _cover(rng, scene)
        shifts = _shifts(rng, int(rng.integers(0, 12)))
        plane = scene.plane if trial % 2 else None
        got = points_in_sweep(scene, centers, radii, shifts, plane, 0.004)
        steps = (centers[None].astype(np.float64) + shifts[:, None]).reshape(-1, 3)
        want = _in_spheres_by_tree(scene.raw_points, steps, np.tile(radii, len(shifts)))
        if plane is not None:
            h = scene.raw_points[want] @ plane[:3].astype(np.float32) + np.float32(plane[3])
            want = want[h > 0.004]
        np.testing.assert_array_equal(np.sort(got), want)


@pytest.mark.parametrize("seed", range(4))
def test_sweeps_hit_is_a_point_strictly_inside_some_step(seed):
    scene = _scene(seed)
    rng = np.random.default_rng(200 + seed)
    covers = [_cover(rng, scene, lift=rng.uniform(0.0, 0.1)) for _ in range(16)]
    centers = np.stack([c for c, _ in covers])
    radii = covers[0][1]
    shifts = np.stack([_shifts(rng, 9)[1:] for _ in covers])
    obstacles = scene.points[~scene.on_plane]
    got = sweeps_hit(by_x(obstacles), centers, radii, shifts)
    tree = cKDTree(obstacles)
    want = []
    for k in range(len(covers)):
        steps = (centers[k][None].astype(np.float64) + shifts[k][:, None]).reshape(-1, 3)
        d, _ = tree.query(steps, k=1)
        want.append(bool((d < np.tile(radii, len(shifts[k]))).any()))
    assert want.count(True) and want.count(False)  # both answers are exercised
    np.testing.assert_array_equal(got, want)
    assert not sweeps_hit(by_x(np.zeros((0, 3))), centers, radii, shifts).any()
    # no shifts: the covers where they are, as the shifts' first step
    np.testing.assert_array_equal(
        sweeps_hit(by_x(obstacles), centers, radii),
        sweeps_hit(by_x(obstacles), centers, radii, np.zeros((len(covers), 1, 3))),
    )


def _contact_friction_by_arrays(points, normals, center, rotation, depth, x_min, half_height):
    """The array definition of ``analytic.contact_friction`` (its documented rule, in numpy)."""
    loc = (np.asarray(points, np.float64) - center) @ rotation
    nrm = np.asarray(normals, np.float64) @ rotation
    x, y_cl, z = loc[:, 0], loc[:, 1], loc[:, 2]
    slab = (x >= x_min) & (x <= depth)
    mu = np.full(2, np.nan)
    for i, side in enumerate((1.0, -1.0)):
        y = side * y_cl
        band = np.flatnonzero(slab & (np.abs(z) <= half_height))
        if len(band) == 0:
            continue
        c = band[np.argmax(y[band])]
        past = y - y[c]
        runs_on = (
            (past > RUNS_ON[0]) & (past <= RUNS_ON[1])
            & (np.abs(z - z[c]) <= RUNS_ON_TOLERANCE[0])
            & (np.abs(x - x[c]) <= RUNS_ON_TOLERANCE[1]) & ~slab
        )  # fmt: skip
        if runs_on.sum() >= RUNS_ON_POINTS:
            cos = side * nrm[c, 1]
            mu[i] = np.sqrt(max(1.0 - cos**2, 0.0)) / cos if cos > 1e-3 else 1e3
            continue
        near = slab & (np.abs(z - z[c]) <= OUTLINE_HALF_WINDOW)
        yn, zn = y[near], z[near]
        bins = np.floor((zn - z[c]) / OUTLINE_BIN).astype(np.int64)
        order = np.lexsort((-yn, bins))
        first = np.concatenate([[True], bins[order][1:] != bins[order][:-1]])
        if first.sum() >= OUTLINE_MIN_BINS:
            mu[i] = abs(np.polyfit(zn[order][first], yn[order][first], 1)[0])
    return mu


@pytest.mark.parametrize("seed", range(5))
def test_contact_friction_is_its_array_definition(seed):
    scene = _scene(seed)
    rng = np.random.default_rng(300 + seed)
    compared = 0
    for _ in range(40):
        center = scene.points[rng.integers(len(scene.points))].astype(np.float64)
        rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        rows = np.flatnonzero(np.linalg.norm(scene.raw_points - center, axis=1) < 0.03)
        pts, nrm = scene.raw_points[rows], scene.normals[scene.raw_voxel[rows]]
        depth = float(rng.uniform(0.005, 0.03))
        want = _contact_friction_by_arrays(pts, nrm, center, rotation, depth, -0.01, 0.01)
        at = contact_friction(
            scene.raw_points, scene.normals, center, rotation, depth, -0.01, 0.01,
            normal_of=scene.raw_voxel, rows=rows,
        )  # fmt: skip
        np.testing.assert_allclose(at, want, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(
            contact_friction(pts, nrm, center, rotation, depth, -0.01, 0.01), want, rtol=1e-6
        )
        compared += int(np.isfinite(want).sum())
    assert compared > 20


def test_voxel_members_concatenates_the_voxels_points_in_order():
    rng = np.random.default_rng(0)
    voxel_of = rng.integers(0, 50, 400)
    order, starts = group_by_voxel(voxel_of, 50)
    voxels = np.array([7, 3, 49, 0, 22])
    want = np.concatenate([np.flatnonzero(voxel_of == v) for v in voxels])
    np.testing.assert_array_equal(voxel_members(order, starts, voxels), want)
    assert len(voxel_members(order, starts, np.zeros(0, np.int64))) == 0


@pytest.mark.parametrize("name", ["inspire", "parallel_jaw"])
def test_preshapes_hold_every_preshape_a_grasp_can_take(name):
    hand = get_hand(name)
    rng = np.random.default_rng(1)
    n = 400
    types = rng.integers(0, len(hand.grasp_types), n)
    cfg = hand.grasp_configuration(types, rng.uniform(0.0, 0.12, n), rng.uniform(0.0, 0.04, n))
    table = {row.tobytes() for row in hand.preshapes()}
    assert all(row.tobytes() in table for row in cfg.q_preshape)


def test_covers_collide_is_the_plane_or_a_point_inside_on_both_threads():
    from multigrasp.planning import collision

    scene = _scene(9)
    cs = collision.build_collision_scene(scene)
    rng = np.random.default_rng(9)
    covers = [_cover(rng, scene, lift=rng.uniform(0.0, 0.12)) for _ in range(3 * 64)]
    centers, radii = np.stack([c for c, _ in covers]), covers[0][1]
    h = centers @ cs.plane[:3].astype(np.float32) + np.float32(cs.plane[3])
    d, _ = cKDTree(cs.points).query(centers.reshape(-1, 3), k=1)
    want = (h < radii + cs.plane_clearance).any(1) | (d.reshape(len(covers), -1) < radii).any(1)
    assert 0 < want.sum() < len(want)
    np.testing.assert_array_equal(collision.covers_collide(cs, centers, radii), want)
    np.testing.assert_array_equal(collision.covers_collide(cs, centers[:5], radii), want[:5])
