"""One simulated depth-camera cloud written as a PLY file plus its camera pose in a sidecar JSON,
the input a user's own camera would give the planner (`multigrasp sim render`).

The cloud is what the simulator's overhead D415-like camera sees of a table-top scene
(``sim.scenes``): camera frame (OpenCV axes: x right, y down, z forward), metres, depth noise and
edge dropout included. The sidecar ``<stem>.json`` holds ``{"camera_pose": 4×4 camera→world
(row-major; world z up, table top at z = 0), ...}``, the form ``multigrasp plan --camera-pose``
reads.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import open3d as o3d

from .scenes import Scene, make_scene

__all__ = ["render_cloud", "sidecar_path", "write_sample"]


def render_cloud(
    seed: int,
    num_objects: int = 4,
    objects: str = "builtin",
    categories: list[str] | None = None,
    max_points: int | None = None,
) -> tuple[np.ndarray, np.ndarray, Scene]:
    """Render one noisy camera cloud of a scene fully determined by ``seed``.

    Args:
        seed: scene seed (objects, placement, camera pose and depth noise).
        num_objects: objects on the table.
        objects: ``"builtin"`` (procedural categories) or a folder of meshes / URDFs.
        categories: builtin categories to draw from (default all).
        max_points: keep at most this many points (a seeded uniform subsample; None keeps all,
            ~100k). The sample clouds are subsampled only to keep the repository small.

    Returns:
        points (N,3) float32 camera frame (m), camera_pose (4,4) float64 camera→world, the
        scene.
    """
    if objects == "builtin":
        scene = make_scene(seed=seed, num_objects=num_objects, categories=categories)
    else:
        # A folder's objects are placed by the same rules the closed-loop runs use.
        from .clearing import ObjectSource, _scene_of

        pool = ObjectSource(objects).load()
        scene = _scene_of(seed, num_objects, pool)
    cloud = scene.render()
    points = cloud.points
    if max_points is not None and len(points) > max_points:
        rng = np.random.default_rng([seed, 2])
        points = points[np.sort(rng.choice(len(points), max_points, replace=False))]
    return points, cloud.camera_pose, scene


def sidecar_path(cloud_path: str | Path) -> Path:
    """The camera-pose sidecar of a cloud file: ``scene.ply`` → ``scene.json``."""
    return Path(cloud_path).with_suffix(".json")


def write_sample(
    path: str | Path, points: np.ndarray, camera_pose: np.ndarray, meta: dict | None = None
) -> Path:
    """Write ``points`` (N,3) m as a binary PLY at ``path`` and ``camera_pose`` (4,4) with
    ``meta`` as its sidecar JSON; returns the sidecar's path."""
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise ValueError(f"--out must end in .ply, got {path.name}")
    path.parent.mkdir(parents=True, exist_ok=True)
    # The tensor API keeps float32 (the legacy one writes doubles: twice the bytes).
    pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.ascontiguousarray(points, np.float32)))
    if not o3d.t.io.write_point_cloud(str(path), pcd, write_ascii=False):
        raise OSError(f"could not write {path}")
    side = sidecar_path(path)
    rows = ",\n  ".join(json.dumps(r) for r in np.round(camera_pose, 9).tolist())
    rest = "".join(f',\n "{k}": {json.dumps(v)}' for k, v in (meta or {}).items())
    side.write_text(f'{{\n "camera_pose": [\n  {rows}\n ]{rest}\n}}\n')
    return side
