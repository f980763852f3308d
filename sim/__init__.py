"""multigrasp.sim: procedural objects, table-top scenes and a virtual depth camera.

The MuJoCo grasp trials build on these scenes; everything here needs only numpy, trimesh and
Open3D, and is deterministic under a seed.
"""

from .camera import DepthCamera, DepthNoise, depth_to_cloud, look_at
from .objects import (
    ALL_CATEGORIES,
    CATEGORIES,
    CLEARING_CATEGORIES,
    SimObject,
    load_objects,
    make_object,
    stable_poses,
)
from .scenes import Scene, SceneCloud, make_scene, make_table

__all__ = [
    "ALL_CATEGORIES",
    "CATEGORIES",
    "CLEARING_CATEGORIES",
    "DepthCamera",
    "DepthNoise",
    "Scene",
    "SceneCloud",
    "SimObject",
    "depth_to_cloud",
    "load_objects",
    "look_at",
    "make_object",
    "make_scene",
    "make_table",
    "stable_poses",
]
