"""Where a second look should go: the object points the image border cuts, and the camera pose
that centres them (docs/design.md §11, "plate policies").

An object the border cuts is seen in part: the planner's lever-arm weight takes the centroid of
the visible part, and the unseen-space check refuses fingers that reach out of view beside it,
so such objects are left on the plate about twice as often as objects in full view
(docs/experiments.md, "Clearing the plate"). A camera that can move (on the wrist) sees the
object whole from a pose shifted parallel to the table until its optical axis meets the cut.

Frames: ``border_cut`` works in the cloud (camera) frame; ``look_again_pose`` in any frame whose
``up`` is the table's normal (the simulator's world, an arm's base). Metres.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from multigrasp.planning.preprocess import SceneCloud

__all__ = ["MIN_CUT_POINTS", "border_cut", "look_again_pose"]

#: Cut voxels (5 mm) below which the border is taken to cut nothing: speckle at the edge.
MIN_CUT_POINTS = 4


def border_cut(scene: SceneCloud) -> tuple[np.ndarray, int] | None:
    """(mean (3,) float64 cloud frame, count) of the observed object points the image border
    cuts: points above the support plane (``object_points_mask``) within ``VIEW_EDGE_BAND`` of
    the view's edge. None when the cloud is not a whole camera view (no support plane) or the
    border cuts fewer than ``MIN_CUT_POINTS``."""
    # here, not at the top: the robot-side executor imports this module for look_again_pose,
    # and a cell's client stays free of the planner's heavy libraries
    from multigrasp.planning.collision import VIEW_EDGE_BAND
    from multigrasp.planning.preprocess import inside_view, object_points_mask

    if scene.view is None:
        return None
    obj = scene.points[object_points_mask(scene)]
    cut = obj[inside_view(scene.view, obj) < VIEW_EDGE_BAND] if len(obj) else obj
    if len(cut) < MIN_CUT_POINTS:
        return None
    return cut.mean(axis=0).astype(np.float64), len(cut)


def look_again_pose(
    camera_pose: np.ndarray, point: np.ndarray, up: np.ndarray | None = None
) -> np.ndarray | None:
    """(4,4) the camera pose moved parallel to the table (perpendicular to ``up``) until its
    optical axis (+z) meets ``point`` at the point's height; orientation and height stay. None
    when the axis runs parallel to the table (it never reaches the point's height).

    camera_pose: (4,4) camera → frame; point: (3,) in that frame (m); up: (3,) the table's
    normal in that frame (default +z)."""
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, np.float64)
    up = up / np.linalg.norm(up)
    pose = np.array(camera_pose, np.float64)
    eye, axis = pose[:3, 3], pose[:3, 2]
    along = float(axis @ up)
    if abs(along) < 1e-6:
        return None
    target = np.asarray(point, np.float64)
    hit = eye + axis * float((target - eye) @ up) / along  # the axis at the point's height
    shift = target - hit
    pose[:3, 3] += shift - (shift @ up) * up  # parallel to the table only
    return pose
