"""Table-top scenes: objects resting on a table under an overhead depth camera.

World frame: the table top is the plane z = 0 with +z up; objects are placed in a region
around the origin. A scene is a pure function of its seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from .camera import SIM_STREAM, DepthCamera, depth_to_cloud, look_at
from .objects import CATEGORIES, SimObject, make_object, stable_poses

__all__ = ["Scene", "SceneCloud", "make_scene", "make_table"]

TABLE_SIZE: tuple[float, float] = (1.0, 0.8)  # m
TABLE_THICKNESS = 0.02  # m
REGION: tuple[float, float] = (0.4, 0.3)  # m, where objects are placed


@dataclass
class SceneCloud:
    """One rendered view of a scene.

    Attributes:
        points: (N,3) float32 camera-frame points (m).
        labels: (N,) int32 object index per point, -1 for the table.
        camera_pose: (4,4) float64 camera-to-world transform.
        depth: (H,W) float32 depth image (m), 0 = no return.
        intrinsics: (3,3) float64 camera matrix K (px).
    """

    points: np.ndarray
    labels: np.ndarray
    camera_pose: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray


def make_table(size: tuple[float, float] = TABLE_SIZE) -> trimesh.Trimesh:
    """Table as a box of ``size`` (x, y) m, 2 cm thick, top face at z = 0, centred at the origin."""
    table = trimesh.creation.box(extents=(size[0], size[1], TABLE_THICKNESS))
    table.apply_translation((0.0, 0.0, -TABLE_THICKNESS / 2))
    return table


@dataclass
class Scene:
    """Objects at rest on a table, seen by one camera.

    Attributes:
        objects: the objects, each in its own frame.
        poses: (4,4) float64 object-to-world transform per object.
        table: table mesh in the world frame, top face at z = 0.
        camera: the depth camera (its ``pose`` is camera-to-world).
        seed: seed the scene was made from (``render`` derives its default noise from it).
    """

    objects: list[SimObject]
    poses: list[np.ndarray]
    table: trimesh.Trimesh
    camera: DepthCamera
    seed: int | None = None

    def meshes_world(self) -> list[trimesh.Trimesh]:
        """Object meshes posed in the world frame (m), new copies, in object order."""
        return [
            o.mesh.copy().apply_transform(p) for o, p in zip(self.objects, self.poses, strict=True)
        ]

    def meshes_camera(self) -> list[trimesh.Trimesh]:
        """Object meshes in the camera frame (m), new copies, in object order."""
        world_to_cam = np.linalg.inv(self.camera.pose)
        return [
            o.mesh.copy().apply_transform(world_to_cam @ p)
            for o, p in zip(self.objects, self.poses, strict=True)
        ]

    def table_plane_camera(self) -> np.ndarray:
        """Table-top plane [a, b, c, d] (4,) float64 in the camera frame.

        Points p on the table satisfy a*x + b*y + c*z + d = 0; (a, b, c) is the unit normal,
        pointing toward the camera, so d > 0 is the camera's height above the table (m).
        """
        rot, t = self.camera.pose[:3, :3], self.camera.pose[:3, 3]
        up = np.array([0.0, 0.0, 1.0])
        plane = np.append(rot.T @ up, up @ t)
        return plane if plane[3] >= 0 else -plane

    def render(
        self, rng: np.random.Generator | int | None = None, noise: bool = True
    ) -> SceneCloud:
        """Render the camera's depth image and its point cloud.

        Args:
            rng: noise generator or seed; ``None`` derives one from the scene seed, so a
                scene renders the same cloud every time.
            noise: False renders ideal depth (no noise, no dropouts).

        Returns:
            A ``SceneCloud``: every valid pixel becomes a point (~100k with ``SIM_STREAM``,
            ~300k at 640x480), labelled with its object index or -1 for the table.
        """
        if not isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(
                [0 if self.seed is None else self.seed, 1] if rng is None else rng
            )
        meshes = [*self.meshes_world(), self.table]
        depth, ids = self.camera.render_depth(meshes, rng if noise else None)
        ids[ids == len(self.objects)] = -1  # the table is background
        points, labels = depth_to_cloud(depth, self.camera.intrinsics, ids)
        return SceneCloud(
            points=points,
            labels=labels,
            camera_pose=self.camera.pose.copy(),
            depth=depth,
            intrinsics=self.camera.intrinsics,
        )


# ---------------------------------------------------------------------------------------------
# placement


def _rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _separation(a: np.ndarray, b: np.ndarray) -> float:
    """Separating-axis gap (m) between convex polygons (N,2), (M,2) in CCW order.

    The largest separation along the polygons' edge normals: a lower bound on their distance
    (equal to it for edge-to-edge configurations), negative when they overlap.
    """
    best = -np.inf
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack([edges[:, 1], -edges[:, 0]])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        pa, pb = a @ normals.T, b @ normals.T  # (N,E), (M,E)
        gap = np.maximum(pb.min(0) - pa.max(0), pa.min(0) - pb.max(0))
        best = max(best, float(gap.max()))
    return best


def _footprint(vertices: np.ndarray) -> np.ndarray:
    """(K,2) CCW convex hull of the xy projection of (N,3) vertices (m)."""
    xy = vertices[:, :2]
    return xy[ConvexHull(xy).vertices]


def _place(
    rng: np.random.Generator,
    obj: SimObject,
    placed: list[np.ndarray],
    region: np.ndarray,
    clutter: float,
    tries: int,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Find a resting pose for ``obj`` clear of the ``placed`` footprints.

    Returns the (4,4) object-to-world pose and its (K,2) footprint, or None after ``tries``.
    """
    rotations, prob = stable_poses(obj.mesh)
    rest = rotations[rng.choice(len(prob), p=prob)]
    hull_v = obj.mesh.convex_hull.vertices
    base = hull_v @ rest.T
    lift = -base[:, 2].min()
    fp0 = _footprint(base)
    half = region / 2
    for _ in range(tries):
        yaw = rng.uniform(-np.pi, np.pi)
        fp = fp0 @ _rot_z(yaw)[:2, :2].T
        lo, hi = -half - fp.min(0), half - fp.max(0)
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)  # larger than the region: centre it
        xy = rng.uniform(lo, hi)
        fp = fp + xy
        # most objects keep a 1 cm gap; some sit close (a few mm) to make clutter
        gap = 0.003 if rng.random() < clutter else 0.01
        if all(_separation(fp, other) >= gap for other in placed):
            pose = np.eye(4)
            pose[:3, :3] = _rot_z(yaw) @ rest
            pose[:3, 3] = (xy[0], xy[1], lift)
            return pose, fp
    return None


def _camera_pose(
    rng: np.random.Generator, height: tuple[float, float], max_tilt: float
) -> np.ndarray:
    """Camera-to-world pose (4,4) looking down at the region centre.

    ``height`` is the (min, max) camera height above the table (m); the optical axis is at most
    ``max_tilt`` rad from straight down, at a random azimuth and a random roll about the axis.
    """
    target = np.append(rng.uniform(-0.03, 0.03, size=2), 0.0)
    tilt = rng.uniform(0.0, max_tilt)
    azimuth = rng.uniform(-np.pi, np.pi)
    h = rng.uniform(*height)
    offset = h * np.array([np.tan(tilt) * np.cos(azimuth), np.tan(tilt) * np.sin(azimuth), 1.0])
    roll = rng.uniform(-np.pi, np.pi)
    return look_at(target + offset, target, up=(np.cos(roll), np.sin(roll), 0.0))


def make_scene(
    seed: int,
    num_objects: int = 5,
    categories: Sequence[str] | None = None,
    camera_height: tuple[float, float] = (0.5, 0.7),
    region: tuple[float, float] = REGION,
    clutter: float = 0.2,
    max_tilt: float = np.deg2rad(15.0),
) -> Scene:
    """Generate a table-top scene, fully determined by ``seed``.

    Objects are drawn from ``categories``, each rests on a stable facet (chosen with its
    quasi-static probability) at a random yaw, lowest point on z = 0, and their footprints
    do not overlap, so no two objects interpenetrate.

    Args:
        seed: the scene's seed.
        num_objects: how many objects.
        categories: categories to draw from uniformly (default: all of ``CATEGORIES``).
        camera_height: (min, max) height of the camera above the table (m).
        region: (x, y) size (m) of the placement area centred at the origin; it grows when the
            objects do not fit.
        clutter: fraction of placements allowed a 3 mm gap instead of 1 cm.
        max_tilt: rad, largest angle between the optical axis and straight down.

    Returns:
        The ``Scene``.
    """
    rng = np.random.default_rng(seed)
    cats = tuple(categories) if categories else CATEGORIES
    area = np.asarray(region, dtype=float)
    limit = np.asarray(TABLE_SIZE) - 0.05
    objects: list[SimObject] = []
    poses: list[np.ndarray] = []
    footprints: list[np.ndarray] = []
    while len(objects) < num_objects:
        obj = make_object(rng, cats[int(rng.integers(len(cats)))])
        placed = _place(rng, obj, footprints, area, clutter, tries=50)
        if placed is None:
            if np.all(area >= limit):
                raise ValueError(f"cannot fit {num_objects} objects on the table")
            area = np.minimum(area * 1.1, limit)  # crowded: spread out rather than give up
            continue
        objects.append(obj)
        poses.append(placed[0])
        footprints.append(placed[1])
    camera = DepthCamera(pose=_camera_pose(rng, camera_height, max_tilt), **SIM_STREAM)
    return Scene(objects=objects, poses=poses, table=make_table(), camera=camera, seed=seed)
