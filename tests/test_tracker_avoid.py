"""Tracker.start(avoid=...): the first grasp is not taken where the person's hand is."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from multigrasp.planning.planner import Planner
from multigrasp.planning.tracker import NoGraspToTrackError, Tracker
from multigrasp.sim.camera import SIM_STREAM, DepthCamera, depth_to_cloud, look_at
from multigrasp.sim.scenes import make_table


@pytest.fixture(scope="module")
def scene():
    """A box on a table seen from a corner: (N,3) camera-frame cloud, camera pose (4,4)."""
    camera = DepthCamera(pose=look_at([0.2, -0.25, 0.5], [0.0, 0.0, 0.03]), **SIM_STREAM)
    box = trimesh.creation.box(extents=[0.05, 0.12, 0.06]).apply_translation([0, 0, 0.03])
    depth, ids = camera.render_depth([box, make_table()], np.random.default_rng(0))
    return depth_to_cloud(depth, camera.intrinsics, ids)[0], camera.pose


def test_start_passes_over_grasps_at_the_avoided_points(scene):
    points, pose = scene
    tracker = Tracker(Planner())
    free = tracker.start(points, camera_pose=pose, num_seeds=256)
    G = np.linalg.inv(pose) @ free.pose  # the best grasp, camera frame
    # the person's hand is where the best grasp is: every point within 3 cm of it
    near = points[np.linalg.norm(points - G[:3, 3], axis=1) < 0.03]
    other = tracker.start(points, camera_pose=pose, avoid=near, num_seeds=256)
    g = (np.linalg.inv(pose) @ other.pose)[:3, 3]
    assert cKDTree(near).query(g)[0] >= tracker.config.avoid_distance
    with pytest.raises(NoGraspToTrackError):
        tracker.start(points, camera_pose=pose, avoid=points, num_seeds=256)
