"""Virtual depth camera: CPU ray casting (Open3D) with a D415-like noise model.

Conventions (OpenCV): camera x right, y down, z forward; ``pose`` maps camera to world; depth
is the z coordinate in the camera frame (m), 0 where there is no return. Pixel (u, v) is
column u, row v, and its ray passes through ((u - cx)/fx, (v - cy)/fy, 1).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d
import trimesh

__all__ = ["DepthCamera", "DepthNoise", "depth_to_cloud", "look_at"]


@dataclass
class DepthNoise:
    """Depth sensor artefacts, all off with ``DepthNoise(enabled=False)``.

    Attributes:
        sigma_base: m, constant part of the depth standard deviation.
        sigma_quad: 1/m, quadratic part: sigma(z) = sigma_base + sigma_quad * z^2 (stereo
            depth error grows with the square of distance).
        edge_threshold: m, a depth jump larger than this to a 4-neighbour (or a neighbour with no
            return) marks a pixel as lying on a depth discontinuity.
        edge_width: pixels, the discontinuity band is dilated by this much (stereo matching
            fails over a few pixels, not one).
        edge_dropout: probability that a discontinuity pixel returns nothing.
        missing: probability that any other pixel returns nothing.
        enabled: master switch.
    """

    sigma_base: float = 0.001
    sigma_quad: float = 0.0015
    edge_threshold: float = 0.01
    edge_width: int = 1
    edge_dropout: float = 0.5
    missing: float = 0.002
    enabled: bool = True

    def sigma(self, z: np.ndarray) -> np.ndarray:
        """Depth standard deviation (m) at depths ``z`` (m), same shape."""
        return self.sigma_base + self.sigma_quad * np.square(z)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera-to-world pose (4,4) float64 of a camera at ``eye`` looking at ``target``.

    Args:
        eye: (3,) camera position in the world (m).
        target: (3,) point the optical axis (+z) passes through (m).
        up: (3,) world direction that appears up in the image (camera -y); must not be
            parallel to the viewing direction.
    """
    eye, target, up = (np.asarray(x, dtype=float) for x in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    norm = np.linalg.norm(x)
    if norm < 1e-9:
        raise ValueError("up is parallel to the viewing direction")
    x /= norm
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, y, z])
    pose[:3, 3] = eye
    return pose


def _edge_mask(depth: np.ndarray, threshold: float, width: int) -> np.ndarray:
    """(H,W) bool: pixels within ``width`` px of a depth jump > ``threshold`` m or a hole."""
    d = np.where(depth > 0, depth, np.inf)  # a hole next to a surface is the largest jump
    edge = np.zeros(depth.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        dy, dx = np.abs(np.diff(d, axis=0)), np.abs(np.diff(d, axis=1))
    dy = ~(dy <= threshold)  # inf - inf = nan: two holes are not an edge, but nan fails <=
    dy &= np.isfinite(d[1:]) | np.isfinite(d[:-1])
    dx = ~(dx <= threshold)
    dx &= np.isfinite(d[:, 1:]) | np.isfinite(d[:, :-1])
    edge[1:] |= dy
    edge[:-1] |= dy
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    for _ in range(width):
        grown = edge.copy()
        grown[1:] |= edge[:-1]
        grown[:-1] |= edge[1:]
        grown[:, 1:] |= edge[:, :-1]
        grown[:, :-1] |= edge[:, 1:]
        edge = grown
    return edge & (depth > 0)


@functools.lru_cache(maxsize=8)
def _pixel_directions(
    width: int, height: int, fx: float, fy: float, cx: float, cy: float
) -> np.ndarray:
    """(H*W,3) float32 camera-frame ray directions with z = 1, row-major; cached, read-only."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    d = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], axis=-1).reshape(-1, 3)
    d = d.astype(np.float32)
    d.flags.writeable = False
    return d


#: The simulator's depth stream: the D415's 424×240 mode (its 1280×720 sensor scaled by 1/3,
#: ~69° × 43° field of view), ~100k points per frame. Its pixels are 2 mm at 0.6 m, finer than
#: the planner's 5 mm voxels, and a third of the 640×480 points keeps trials fast.
SIM_STREAM: dict[str, float] = dict(width=424, height=240, fx=306.0, fy=306.0, cx=212.0, cy=120.0)


@dataclass
class DepthCamera:
    """A pinhole depth camera (RealSense D415-like at 640x480 by default; the simulator's
    scenes use ``SIM_STREAM``).

    Attributes:
        width, height: image size (px).
        fx, fy, cx, cy: intrinsics (px).
        pose: (4,4) camera-to-world transform (m), OpenCV axes.
        near, far: m; returns outside [near, far] are dropped, as the sensor does.
        noise: the artefact model applied when rendering with a generator.
    """

    width: int = 640
    height: int = 480
    fx: float = 615.0
    fy: float = 615.0
    cx: float = 320.0
    cy: float = 240.0
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    near: float = 0.15
    far: float = 3.0
    noise: DepthNoise = field(default_factory=DepthNoise)

    @property
    def intrinsics(self) -> np.ndarray:
        """(3,3) float64 matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def rays(self) -> np.ndarray:
        """(H*W,6) float32 world-frame rays [origin, direction], row-major over pixels.

        Directions have unit z in the camera frame, so the ray parameter of a hit is its depth.
        """
        d_cam = _pixel_directions(self.width, self.height, self.fx, self.fy, self.cx, self.cy)
        rays = np.empty((d_cam.shape[0], 6), dtype=np.float32)
        rays[:, :3] = self.pose[:3, 3]
        rays[:, 3:] = d_cam @ self.pose[:3, :3].T.astype(np.float32)
        return rays

    def render_depth(
        self, meshes: list[trimesh.Trimesh], rng: np.random.Generator | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Ray-cast a depth image of world-frame meshes.

        Args:
            meshes: triangle meshes in the world frame (m).
            rng: generator for the noise model; ``None`` renders ideal depth (no noise, no
                dropouts).

        Returns:
            depth (H,W) float32 m, 0 = no return; ids (H,W) int32, the index into ``meshes``
            of the surface each pixel sees, -1 where depth is 0.
        """
        scene = o3d.t.geometry.RaycastingScene()
        geometry_to_index = {}
        for i, m in enumerate(meshes):
            gid = scene.add_triangles(
                o3d.core.Tensor(np.ascontiguousarray(m.vertices, dtype=np.float32)),
                o3d.core.Tensor(np.ascontiguousarray(m.faces, dtype=np.uint32)),
            )
            geometry_to_index[int(gid)] = i
        hit = scene.cast_rays(o3d.core.Tensor(self.rays()))
        shape = (self.height, self.width)
        depth = hit["t_hit"].numpy().reshape(shape)
        gids = hit["geometry_ids"].numpy().reshape(shape).astype(np.int64)
        lut = np.full(max(geometry_to_index, default=0) + 2, -1, dtype=np.int32)
        for gid, i in geometry_to_index.items():
            lut[gid] = i
        valid = np.isfinite(depth) & (depth >= self.near) & (depth <= self.far)
        ids = np.where(valid, lut[np.minimum(gids, len(lut) - 1)], -1).astype(np.int32)
        depth = np.where(valid, depth, 0.0).astype(np.float32)
        if rng is not None and self.noise.enabled:
            depth = self._corrupt(depth, rng)
            ids[depth == 0] = -1
        return depth, ids

    def _corrupt(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Apply the noise model to ideal ``depth`` (H,W) m; returns a new (H,W) float32 array."""
        nz = self.noise
        edge = _edge_mask(depth, nz.edge_threshold, nz.edge_width)
        u = rng.random(depth.shape)
        drop = np.where(edge, u < nz.edge_dropout, u < nz.missing)
        noisy = depth + rng.standard_normal(depth.shape).astype(np.float32) * nz.sigma(depth)
        keep = (depth > 0) & ~drop & (noisy >= self.near) & (noisy <= self.far)
        return np.where(keep, noisy, 0.0).astype(np.float32)


def depth_to_cloud(
    depth: np.ndarray, intrinsics: np.ndarray, ids: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project a depth image to a point cloud in the camera frame.

    Args:
        depth: (H,W) depth (m), 0 = no return.
        intrinsics: (3,3) camera matrix K (px).
        ids: optional (H,W) int per-pixel labels to carry over to the points.

    Returns:
        points (N,3) float32 m for the N valid pixels in row-major order; labels (N,) int32
        from ``ids`` (all -1 when ``ids`` is None).
    """
    v, u = np.nonzero(depth > 0)
    z = depth[v, u].astype(np.float32)
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    points = np.empty((z.shape[0], 3), dtype=np.float32)
    points[:, 0] = (u - cx) / fx * z
    points[:, 1] = (v - cy) / fy * z
    points[:, 2] = z
    labels = np.full(z.shape[0], -1, dtype=np.int32) if ids is None else ids[v, u].astype(np.int32)
    return points, labels
