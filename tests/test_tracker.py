"""The grasp tracker (planning.tracker): a rendered box moved by known motions keeps its grasp;
taken away, the track is lost; the correspondence matrix recovers circular shifts."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from multigrasp.planning.planner import Planner
from multigrasp.planning.preprocess import ball_crop
from multigrasp.planning.tracker import (
    Tracker,
    TrackerConfig,
    circular_similarity,
    refine_shift,
)
from multigrasp.sim.camera import SIM_STREAM, DepthCamera, depth_to_cloud, look_at
from multigrasp.sim.scenes import make_table

# a corner view: three faces of the box are seen, so its motion is observable
CAMERA = DepthCamera(pose=look_at([0.2, -0.25, 0.5], [0.0, 0.0, 0.03]), **SIM_STREAM)
BOX = trimesh.creation.box(extents=[0.05, 0.12, 0.06]).apply_translation([0, 0, 0.03])


def render(T: np.ndarray | None, seed: int) -> np.ndarray:
    """(N,3) camera-frame cloud of the table and, unless T is None, the box moved by T."""
    meshes = [make_table()] if T is None else [BOX.copy().apply_transform(T), make_table()]
    depth, ids = CAMERA.render_depth(meshes, np.random.default_rng(seed))
    return depth_to_cloud(depth, CAMERA.intrinsics, ids)[0]


def motion(i: int) -> np.ndarray:
    """The box's pose at frame i: slides 4 mm and 2 mm per frame, turns 4° per frame."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", 4.0 * i, degrees=True).as_matrix()
    T[:3, 3] = [0.004 * i, 0.002 * i, 0.0]
    return T


@pytest.fixture(scope="module")
def tracker() -> Tracker:
    return Tracker(Planner())


@pytest.fixture(scope="module")
def started(tracker):
    track = tracker.start(render(np.eye(4), 0), camera_pose=CAMERA.pose, num_seeds=512)
    return track, track.pose.copy()


def test_correspondence_matrix_finds_the_shift():
    rng = np.random.default_rng(0)
    template = rng.random((12, 5, 2)).astype(np.float32)
    feats = np.stack([np.roll(template, k, axis=0) for k in (0, 3, 7)])
    sim = circular_similarity(template, feats)
    assert sim.shape == (3, 12) and np.all((sim >= 0) & (sim <= 1))
    assert sim.argmax(axis=1).tolist() == [0, 3, 7]
    np.testing.assert_allclose(sim.max(axis=1), 1.0, atol=1e-6)
    # a symmetric peak has its vertex on the step; a lopsided one leans to its higher side
    assert abs(refine_shift(np.array([[0.5, 0.9, 1.0, 0.9, 0.5]]), np.array([2]))[0]) < 1e-6
    assert refine_shift(np.array([[0.5, 0.95, 1.0, 0.8, 0.5]]), np.array([2]))[0] < 0


def test_tracks_a_sliding_turning_box(tracker, started):
    track0, G0 = started
    track = _copy(track0)
    errors, angles, sims = [], [], []
    for i in range(1, 13):
        T = motion(i)
        before = track.pose.copy()
        up = tracker.update(track, render(T, i), camera_pose=CAMERA.pose)
        assert not up.lost and 0.0 <= up.similarity <= 1.0
        sims.append(up.similarity)
        truth = T @ G0
        errors.append(np.linalg.norm(track.pose[:3, 3] - truth[:3, 3]))
        rel = track.pose[:3, :3].T @ truth[:3, :3]
        angles.append(np.degrees(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1))))
        # the returned grasp is the tracked pose in this camera frame, its wrist with it
        g = up.grasps
        cam_G = np.linalg.inv(CAMERA.pose) @ track.pose
        np.testing.assert_allclose(g.translation[0], cam_G[:3, 3], atol=1e-5)
        np.testing.assert_allclose(g.wrist[0], cam_G @ track.wrist_in_grasp, atol=1e-5)
    # 12 frames: 5.4 cm of slide and 48° of turn, and the grasp stays on the same spot
    assert max(errors) < 0.008, errors
    assert np.median(errors) < 0.005, errors
    assert max(angles) < 12.0, angles
    assert np.median(sims) > 0.7, sims
    # the in-plane turn the correspondence recovered: the box's, about the grasp's approach
    approach = track.pose[:3, 0]
    turn = Rotation.from_matrix(motion(12)[:3, :3]).as_rotvec() @ approach
    assert abs(up.rotation - turn) < np.deg2rad(20.0), (np.degrees(up.rotation), turn)
    # motion: the world-frame step of the last frame, taking the last pose to this one, and
    # the grasp point's step close to the box's
    np.testing.assert_allclose(up.motion @ before, track.pose, atol=1e-9)
    true_step = (motion(12) @ G0)[:3, 3] - (motion(11) @ G0)[:3, 3]
    assert np.linalg.norm(track.pose[:3, 3] - before[:3, 3] - true_step) < 0.004


def test_taken_away_is_lost_and_comes_back(tracker, started):
    track0, G0 = started
    track = _copy(track0)
    assert not tracker.update(track, render(motion(1), 1), camera_pose=CAMERA.pose).lost
    for i in range(2, 6):
        up = tracker.update(track, render(None, i), camera_pose=CAMERA.pose)
        assert up.similarity < tracker.config.min_similarity
        # one miss is not a lost object (a noisy frame); the second is
        assert up.lost == (i > 2)
    # put back where it was: re-acquired, on the same spot
    up = tracker.update(track, render(motion(1), 9), camera_pose=CAMERA.pose)
    assert not up.lost
    assert np.linalg.norm(track.pose[:3, 3] - (motion(1) @ G0)[:3, 3]) < 0.01


def test_update_is_local(tracker, started):
    """A cloud whose far part changes (the scene seen again 1 m to the side) tracks the same."""
    track0, _ = started
    a, b = _copy(track0), _copy(track0)
    cloud = render(motion(1), 1)
    other = cloud + np.float32([1.0, 0.0, 0.0])
    ua = tracker.update(a, cloud, camera_pose=CAMERA.pose)
    ub = tracker.update(b, np.concatenate([cloud, other]), camera_pose=CAMERA.pose)
    np.testing.assert_allclose(ua.grasps.translation, ub.grasps.translation, atol=1e-6)
    assert set(ua.timing_ms) >= {"crop", "representation", "total"}


def test_config_is_checked():
    with pytest.raises(Exception, match="seed_radius"):
        TrackerConfig(seed_radius=0.5)
    with pytest.raises(Exception, match="similarity"):
        TrackerConfig(min_similarity=0.9, reacquire_similarity=0.5)


def _copy(track):
    """An independent copy of a started track (updates replace its arrays, never edit them)."""
    import dataclasses

    return dataclasses.replace(track)


def test_ball_crop_is_the_strict_ball():
    rng = np.random.default_rng(3)
    pts = rng.uniform(-0.2, 0.2, (5000, 3)).astype(np.float32)
    centre = np.array([0.01, -0.02, 0.03])
    d = pts - centre.astype(np.float32)
    want = np.flatnonzero(np.einsum("ij,ij->i", d, d) < np.float32(0.1) ** 2)
    got = ball_crop(pts, centre, 0.1)
    assert got.dtype == np.int64 and 0 < len(got) < len(pts)
    np.testing.assert_array_equal(got, want)
    assert len(ball_crop(pts, centre, 0.0)) == 0
