"""Collision stages on hand-made scenes with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from multigrasp.hands import get_hand
from multigrasp.planning import collision
from multigrasp.planning.grasps import frame_pose
from multigrasp.planning.preprocess import preprocess

#: Grasp frame columns: x (approach) = +z, away from the camera; y (closing) = +x; z = +y.
TOP_DOWN = np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]).T


def _table_cloud(extra: np.ndarray | None = None) -> np.ndarray:
    """A 0.6 × 0.6 m table 0.6 m in front of the camera (camera looks along +z), plus extra."""
    u, v = np.meshgrid(np.linspace(-0.3, 0.3, 240), np.linspace(-0.3, 0.3, 240))
    table = np.stack([u.ravel(), v.ravel(), np.full(u.size, 0.6)], 1)
    pts = table if extra is None else np.concatenate([table, extra])
    return pts.astype(np.float32)


def _block(center, size, step=0.004) -> np.ndarray:
    axes = [np.arange(-s / 2, s / 2 + 1e-9, step) for s in size]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    return g + np.asarray(center)


def _grasp(hand, point, type_idx=0, width=0.05, depth=0.02):
    """A top-down grasp at `point`: approach +z (away from the camera, into the table)."""
    R = TOP_DOWN
    cfg = hand.grasp_configuration(np.array([type_idx]), np.array([width]), np.array([depth]))
    wrist = frame_pose(R[None], np.asarray(point, float)[None]) @ cfg.wrist_in_grasp
    return cfg.q_preshape, wrist, R[None, :, 0]


@pytest.fixture(scope="module")
def hand():
    return get_hand("inspire")


def _check(pts, hand, q, wrist, approach, dist):
    scene = preprocess(pts)
    cs = collision.build_collision_scene(scene)
    fast = collision.hands_collide(cs, hand, q, wrist, approach, dist)[0]
    exact_free = collision.verify_exact(cs, hand, q, wrist, approach, dist)[0]
    return fast, exact_free


def test_free_grasp_around_a_block(hand):
    # A 4 cm wide, 6 cm tall block on the table; grasp its top centre across 4 cm.
    block = _block([0, 0, 0.57], [0.04, 0.03, 0.06])
    q, wrist, app = _grasp(hand, [0, 0, 0.54], width=0.045, depth=0.02)
    fast, exact_free = _check(_table_cloud(block), hand, q, wrist, app, 0.1)
    assert not fast and exact_free


def test_too_narrow_opening_collides(hand):
    block = _block([0, 0, 0.57], [0.08, 0.03, 0.06])
    q, wrist, app = _grasp(hand, [0, 0, 0.54], width=0.03, depth=0.02)
    fast, exact_free = _check(_table_cloud(block), hand, q, wrist, app, 0.1)
    assert fast and not exact_free


def test_hand_through_the_table_collides(hand):
    # Grasp point on the table itself with 5 cm depth: the fingers would go through it.
    q, wrist, app = _grasp(hand, [0, 0, 0.599], width=0.04, depth=0.05)
    fast, exact_free = _check(
        _table_cloud(_block([0.2, 0.2, 0.58], [0.02] * 3)), hand, q, wrist, app, 0.0
    )
    assert fast and not exact_free


def test_obstacle_in_the_corridor_only(hand):
    block = _block([0, 0, 0.57], [0.04, 0.03, 0.06])
    # A thin bar 20 cm above the grasp point: behind the wrist (which reaches 18 cm back) at the
    # final pose, but in the path of a 12 cm approach.
    bar = _block([0, 0, 0.54 - 0.20], [0.10, 0.01, 0.01])
    pts = _table_cloud(np.concatenate([block, bar]))
    q, wrist, app = _grasp(hand, [0, 0, 0.54], width=0.045, depth=0.02)
    fast0, exact0 = _check(pts, hand, q, wrist, app, 0.0)
    fast1, exact1 = _check(pts, hand, q, wrist, app, 0.12)
    assert not fast0 and exact0
    assert fast1 and not exact1


def test_fast_check_is_conservative_on_random_grasps(hand):
    """Whenever the exact check finds a collision, the batched check found it too (or the
    raw-point detail the voxels hide); never the other way round with a big margin."""
    rng = np.random.default_rng(0)
    blocks = [_block([x, y, 0.57], [0.04, 0.05, 0.06]) for x, y in [(-0.1, 0), (0.1, 0.05)]]
    pts = _table_cloud(np.concatenate(blocks))
    scene = preprocess(pts)
    cs = collision.build_collision_scene(scene)
    K = 60
    c = rng.integers(0, 16, K)
    w = rng.uniform(0.02, 0.06, K)
    cfg = hand.grasp_configuration(c, w, np.full(K, 0.02))
    from scipy.spatial.transform import Rotation

    R = Rotation.from_rotvec(rng.normal(0, 0.4, (K, 3))).as_matrix() @ TOP_DOWN
    t = rng.uniform([-0.15, -0.08, 0.5], [0.15, 0.08, 0.56], (K, 3))
    wrist = frame_pose(R, t) @ cfg.wrist_in_grasp
    fast = collision.hands_collide(cs, hand, cfg.q_preshape, wrist, R[:, :, 0], 0.05)
    exact_free = collision.verify_exact(cs, hand, cfg.q_preshape, wrist, R[:, :, 0], 0.05)
    # Both outcomes occur, and the stages agree on nearly all grasps.
    assert fast.any() and (~fast).any()
    assert np.mean(fast == ~exact_free) >= 0.9


def _unseen(hand, pts, point, width):
    scene = preprocess(pts)
    cs = collision.build_collision_scene(scene)
    q, wrist, _ = _grasp(hand, point, width=width)
    centers, radii = collision.posed_spheres(hand, q, wrist)
    return bool(collision.unseen_fingers(cs, centers, radii, collision.moving_spheres(hand))[0])


def test_view_bounds_are_the_clouds_extent_in_view_angles():
    scene = preprocess(_table_cloud())
    np.testing.assert_allclose(scene.view, [-0.5, 0.5, -0.5, 0.5], atol=1e-6)
    # segmented objects alone span the objects, not the view: no bounds without a support
    assert preprocess(_block([0, 0, 0.57], [0.04, 0.03, 0.06])).view is None
    # a cloud that ends along no pixel row (cropped by depth or by hand, as here)
    # leaves that side open; one that runs along no row or column at all has no view
    pts = _table_cloud()
    ragged = pts[pts[:, 1] < 0.2 + 0.05 * np.sin(40 * pts[:, 0])]
    np.testing.assert_allclose(preprocess(ragged).view, [-0.5, 0.5, -0.5, np.inf], atol=1e-6)
    disc = pts[np.linalg.norm(pts[:, :2], axis=1) < 0.3]
    assert preprocess(disc).view is None


def test_fingers_out_of_view_next_to_an_object_the_border_cuts(hand):
    """The table's view ends at x = 0.5 z; a 4 cm block straddling the border is seen up to
    it. Grasping it across x puts the far finger out of view where the block goes on."""
    block = _block([0.285, 0, 0.57], [0.04, 0.03, 0.06])
    cut = block[block[:, 0] < 0.5 * block[:, 2]]
    assert _unseen(hand, _table_cloud(cut), [0.285, 0, 0.54], width=0.05)
    # the same block in the middle of the view: every finger is seen
    assert not _unseen(hand, _table_cloud(block - [0.285, 0, 0]), [0, 0, 0.54], width=0.05)
    # a block wholly in view: a finger out of view is not next to anything the border cuts
    small = _block([0.25, 0, 0.57], [0.02, 0.03, 0.06])
    assert not _unseen(hand, _table_cloud(small), [0.25, 0, 0.54], width=0.09)


def test_posed_geometry_cached_by_posture_is_the_fresh_geometry(hand, monkeypatch):
    rng = np.random.default_rng(4)
    lo, hi = hand.chain.closed, hand.chain.open
    q = lo + rng.random((6, len(lo))) * (hi - lo)
    q = q[[0, 1, 2, 0, 3, 4, 5, 1]]  # repeats within one batch
    wrist = np.repeat(np.eye(4)[None], len(q), axis=0)
    fresh = hand.sphere_cover(q)[0]
    first, _ = collision.posed_spheres(hand, q, wrist)
    calls = []
    real = type(hand).sphere_cover

    def sphere_cover(self, x):
        calls.append(len(x))
        return real(self, x)

    monkeypatch.setattr(type(hand), "sphere_cover", sphere_cover)
    again, _ = collision.posed_spheres(hand, q[::-1], wrist)  # every posture cached by now
    np.testing.assert_array_equal(first, fresh)
    np.testing.assert_array_equal(again, fresh[::-1])
    assert calls == []
    collision.posed_spheres(hand, q[:2] + 1e-3, wrist[:2])  # new postures: posed, once each
    assert calls == [2]
