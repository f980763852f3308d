"""Preprocessing: from a raw camera cloud to the scene the planner reasons about.

Validation, workspace crop, 5 mm voxel downsampling (keeping the raw-point → voxel map so the
exact collision check can look at every observed point near a grasp), normals oriented to the
camera, and the support plane (RANSAC). All arrays are in the cloud (camera) frame, metres.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from multigrasp.errors import (
    CloudUnitsError,
    EmptyWorkspaceError,
    InvalidCloudError,
    InvalidParameterError,
)
from multigrasp.models.compiled import kernel
from multigrasp.models.voxels import group_by_voxel, voxel_centroids, voxel_members
from multigrasp.planning.threads import background

#: Fewer points than this cannot hold a graspable object plus its support.
MIN_POINTS = 10
#: Narrowest view (tangent range, ~20°) taken for a camera's whole image: depth cameras see
#: 40° or more either way (RealSense D415: 65° × 40°).
MIN_VIEW_SPAN = 0.35
#: A side of the view is an image edge when points within EDGE_BAND (tangent, ~1–2 pixels)
#: of it fill at least EDGE_COVER of EDGE_BINS bins along it.
EDGE_BAND = 0.004
EDGE_BINS = 64
EDGE_COVER = 0.5
#: Segments with fewer voxels than this are strays that join a neighbouring segment.
MIN_SEGMENT = 8


@dataclass
class Workspace:
    """An axis-aligned box, metres, in the world frame when a camera pose is given, else the
    cloud frame."""

    lower: np.ndarray  # (3,)
    upper: np.ndarray  # (3,)

    @classmethod
    def from_bounds(cls, lower, upper) -> Workspace:
        lo = np.asarray(lower, np.float64).reshape(-1)
        hi = np.asarray(upper, np.float64).reshape(-1)
        if lo.shape != (3,) or hi.shape != (3,):
            raise InvalidParameterError("workspace bounds must be two 3-vectors [x, y, z] (m)")
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            raise InvalidParameterError("workspace bounds must be finite")
        if np.any(lo >= hi):
            raise InvalidParameterError(
                f"workspace is empty or inverted: min {lo.tolist()} must be < max {hi.tolist()}"
            )
        return cls(lo, hi)


@dataclass
class SceneCloud:
    """The preprocessed scene. N voxel points, R raw points kept after cropping."""

    points: np.ndarray  # (N,3) float32 voxel centroids
    normals: np.ndarray  # (N,3) float32 unit, pointing toward the camera
    on_plane: np.ndarray  # (N,) bool, inlier of the support plane
    plane: np.ndarray | None  # (4,) float64 [a,b,c,d], unit normal toward the camera, or None
    raw_points: np.ndarray  # (R,3) float32 finite, cropped input points
    raw_voxel: np.ndarray  # (R,) int64 index of each raw point's voxel in `points`
    camera_position: np.ndarray  # (3,) camera origin in the cloud frame
    up: np.ndarray | None  # (3,) world up in the cloud frame when the camera pose is known
    tree: cKDTree  # over `points`
    voxel_size: float
    view: np.ndarray | None = None  # (4,) the camera's view, ``view_bounds``; None: unknown
    _csr: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def raw_indices_in_voxels(self, voxel_index: np.ndarray) -> np.ndarray:
        """(R',) int64 indices into ``raw_points`` of the raw points of the given voxels."""
        order, starts = self.raw_order()
        return voxel_members(order, starts, np.unique(np.asarray(voxel_index, np.int64)))

    def raw_order(self) -> tuple[np.ndarray, np.ndarray]:
        """Raw points grouped by voxel (order and offsets), built on first use."""
        if self._csr is None:
            self._csr = group_by_voxel(self.raw_voxel, len(self.points))
        return self._csr


def validate_cloud(points) -> np.ndarray:
    """Check a cloud's shape and values.

    points: array-like (N,3) metres. Returns (N',3) float32 without the all-zero rows that
    depth cameras emit for no-return pixels. Raises InvalidCloudError for a wrong shape, an
    empty or too small cloud, or any NaN/Inf value (NaN is not a camera convention we can
    interpret safely: a driver emitting it is broken or misconfigured, so we say so).
    """
    try:
        arr = np.asarray(points, dtype=np.float32)
    except (TypeError, ValueError) as exc:
        raise InvalidCloudError(f"cloud points are not numeric: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidCloudError(f"cloud points must have shape (N, 3); got {tuple(arr.shape)}")
    if arr.shape[0] < MIN_POINTS:
        raise InvalidCloudError(
            f"cloud has {arr.shape[0]} points; at least {MIN_POINTS} are needed"
        )
    if not np.isfinite(arr).all():  # the whole array at once: the per-row test is 50x slower
        bad = ~np.isfinite(arr).all(axis=1)
        raise InvalidCloudError(
            f"cloud has {int(bad.sum())} points with NaN or Inf coordinates "
            f"(first at row {int(np.argmax(bad))}); drop invalid depth pixels before sending"
        )
    if np.abs(arr).max() > 100.0:
        raise CloudUnitsError("cloud coordinates exceed 100 m: points must be in metres")
    # Depth cameras (RealSense, Azure Kinect) encode "no return" as depth 0, i.e. the point
    # (0, 0, 0) in the camera frame: never a real surface, so such rows are dropped.
    no_return = (arr[:, 0] == 0) & (arr[:, 1] == 0) & (arr[:, 2] == 0)
    if no_return.any():
        arr = arr[~no_return]
        if arr.shape[0] < MIN_POINTS:
            raise InvalidCloudError(
                f"cloud has only {arr.shape[0]} valid points after dropping "
                f"{int(no_return.sum())} zero (no-return) points"
            )
    return arr


def validate_pose(pose, name: str = "camera_pose") -> np.ndarray:
    """(4,4) float64 rigid transform, or InvalidParameterError (not finite, not rigid)."""
    try:
        T = np.asarray(pose, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{name} must be a 4x4 numeric matrix") from None
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InvalidParameterError(f"{name} must be a finite 4x4 matrix; got shape {T.shape}")
    R = T[:3, :3]
    if (
        not np.allclose(R @ R.T, np.eye(3), atol=1e-3)
        or abs(np.linalg.det(R) - 1) > 1e-3
        or not np.allclose(T[3], [0, 0, 0, 1], atol=1e-6)
    ):
        raise InvalidParameterError(f"{name} is not a rigid transform (rotation must be proper)")
    return T


def view_bounds(points: np.ndarray) -> np.ndarray | None:
    """(4,) [u_min, u_max, v_min, v_max]: the extent of camera-frame points (N,3) m as
    tangents of the view angle (x/z, y/z), ±inf for a side that is not an image edge, or None
    when it spans less than ``MIN_VIEW_SPAN`` either way (a few segmented objects, not a
    camera's whole image) or no side is an edge.

    A depth camera's cloud of a table fills its image, so this is the view frustum: beyond it
    nothing was observed, free or not.
    """
    ahead = points[:, 2] > 1e-6
    # a camera's cloud lies wholly in front of it: no copy then
    front = points if ahead.all() else points[ahead]
    if len(front) == 0:
        return None
    u, v = _tangents(front)
    view = np.array([u.min(), u.max(), v.min(), v.max()], np.float64)
    if min(view[1] - view[0], view[3] - view[2]) < MIN_VIEW_SPAN:
        return None
    # An image edge is a pixel row or column: the cloud runs all along it. A side where it
    # does not (a cloud cropped by depth or by hand, ending on a few points of an object) does
    # not say where the view ends, and is left open.
    along = (v, v, u, u)
    at = (u <= view[0] + EDGE_BAND, u >= view[1] - EDGE_BAND,
          v <= view[2] + EDGE_BAND, v >= view[3] - EDGE_BAND)  # fmt: skip
    spans = ((view[2], view[3]),) * 2 + ((view[0], view[1]),) * 2
    for side, (t, m, (lo, hi)) in enumerate(zip(along, at, spans, strict=True)):
        bins = np.unique(np.floor((t[m] - lo) / (hi - lo) * EDGE_BINS).clip(0, EDGE_BINS - 1))
        if len(bins) < EDGE_COVER * EDGE_BINS:
            view[side] = -np.inf if side % 2 == 0 else np.inf
    return view if np.isfinite(view).any() else None


def inside_view(view: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(...) m: how far inside the view (4,) (``view_bounds``) each camera-frame point (...,3)
    lies, laterally at its own depth; negative outside (and -inf behind the camera)."""
    p = points.astype(np.float64)
    u, v = _tangents(p)
    inside = np.minimum.reduce([u - view[0], view[1] - u, v - view[2], view[3] - v])
    return np.where(p[..., 2] > 1e-6, inside * p[..., 2], -np.inf)


def _tangents(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """View-angle tangents (x/z, y/z) of camera-frame points (...,3)."""
    z = np.maximum(points[..., 2], 1e-6)
    return points[..., 0] / z, points[..., 1] / z


@kernel()
def _in_ball(points, centre, r2):  # pragma: no cover - compiled
    n = 0
    keep = np.empty(points.shape[0], np.int64)
    for i in range(points.shape[0]):
        dx = points[i, 0] - centre[0]
        dy = points[i, 1] - centre[1]
        dz = points[i, 2] - centre[2]
        if dx * dx + dy * dy + dz * dz < r2:
            keep[n] = i
            n += 1
    return keep[:n]


def ball_crop(points: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """Indices (R,) int64, ascending, of the points (N,3) float32 strictly within ``radius``
    (m) of ``centre`` (3,): one compiled pass (the array version made three (N,3) temporaries,
    most of a track update's crop)."""
    pts = np.ascontiguousarray(points, np.float32)
    c = np.asarray(centre, np.float32).reshape(3)
    return _in_ball(pts, c, np.float32(radius) * np.float32(radius))


def crop(points: np.ndarray, workspace: Workspace | None, camera_pose: np.ndarray | None):
    """Indices (R,) of points inside the workspace (world frame if camera_pose, else cloud)."""
    if workspace is None:
        return np.arange(len(points))
    p = points
    if camera_pose is not None:
        p = points @ camera_pose[:3, :3].T.astype(np.float32) + camera_pose[:3, 3].astype(
            np.float32
        )
    inside = np.ones(len(p), bool)
    for k in range(3):  # column by column: numpy's row-wise all over (R,3) is ~20x slower
        inside &= (p[:, k] >= workspace.lower[k]) & (p[:, k] <= workspace.upper[k])
    idx = np.flatnonzero(inside)
    if len(idx) < MIN_POINTS:
        raise EmptyWorkspaceError(
            f"only {len(idx)} of {len(points)} points lie inside the workspace "
            f"{workspace.lower.tolist()}..{workspace.upper.tolist()}"
        )
    return idx


def estimate_normals(
    points: np.ndarray, camera_position: np.ndarray, radius: float = 0.015, max_nn: int = 24
) -> np.ndarray:
    """(N,3) float32 unit normals by local PCA (Open3D), flipped to face the camera."""
    pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.ascontiguousarray(points)))
    pcd.estimate_normals(max_nn=max_nn, radius=radius)
    n = pcd.point.normals.numpy().astype(np.float32)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(norm > 1e-6, n / np.maximum(norm, 1e-6), np.float32([0, 0, 1]))
    flip = np.einsum("ij,ij->i", n, camera_position[None] - points) < 0
    n[flip] *= -1
    return n


def fit_support_plane(
    points: np.ndarray,
    camera_position: np.ndarray,
    up: np.ndarray | None,
    rng: np.random.Generator,
    threshold: float = 0.006,
    min_fraction: float = 0.15,
    max_tilt: float = np.deg2rad(25.0),
    iterations: int = 200,
) -> np.ndarray | None:
    """The support plane [a,b,c,d] (unit normal toward the camera) or None.

    points: (N,3) voxel points. RANSAC on a subsample: `iterations` planes through random point
    triples, scored all at once by their inlier counts. With a known world up only roughly
    horizontal planes count, so a wall or a large box face is not taken for the table. A plane
    holding fewer than `min_fraction` of the points is not a support (an object held in a hand,
    a handover). Open3D's segment_plane is parallel and not reproducible from run to run, and
    a planner must give the same answer for the same cloud and seed, so this is done here.
    """
    sample = points
    if len(points) > 2000:
        sample = points[rng.choice(len(points), 2000, replace=False)]
    if len(sample) < 3 * MIN_POINTS:
        return None
    p = sample.astype(np.float32)
    tri = p[rng.integers(0, len(p), (iterations, 3))]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1)
    ok = length > 1e-9
    normal = (normal / np.maximum(length, 1e-12)[:, None]).astype(np.float32)
    offset = -np.einsum("ij,ij->i", normal, tri[:, 0])
    if up is not None:
        ok &= np.abs(normal @ up) >= np.cos(max_tilt)
    counts = (np.abs(p @ normal.T + offset) < threshold).sum(axis=0)
    counts[~ok] = -1
    best = int(np.argmax(counts))
    if counts[best] < min_fraction * len(sample):
        return None
    plane = np.concatenate([normal[best], [offset[best]]]).astype(np.float64)
    if plane[:3] @ camera_position + plane[3] < 0:
        plane = -plane
    # Two least-squares refits: the inlier set settles, so nearby RANSAC picks converge.
    return _refine_plane(points, _refine_plane(points, plane, threshold), threshold)


def _refine_plane(points: np.ndarray, plane: np.ndarray, threshold: float) -> np.ndarray:
    """Least-squares refit on all inliers, so the plane height is not one RANSAC sample's."""
    d = points @ plane[:3] + plane[3]
    inl = points[np.abs(d) < threshold].astype(np.float64)
    if len(inl) < 3:
        return plane
    c = inl.mean(axis=0)
    # The normal is the scatter matrix's least eigenvector: the same line as the SVD of the
    # (R,3) inliers, from a 3x3 problem (the SVD took 2 ms of a 300k-point plan).
    centred = inl - c
    _, vecs = np.linalg.eigh(centred.T @ centred)
    n = vecs[:, 0] * np.sign(vecs[:, 0] @ plane[:3])
    return np.concatenate([n, [-n @ c]])


def preprocess(
    points,
    *,
    camera_pose=None,
    workspace: Workspace | None = None,
    voxel_size: float = 0.005,
    rng: np.random.Generator | None = None,
    support_plane: bool = True,
) -> SceneCloud:
    """Validate, crop, downsample and analyse one camera cloud.

    points: (N,3) metres in the camera frame (the camera sits at the origin). camera_pose:
    optional (4,4) camera → world; it fixes world up and the frame of the workspace.
    support_plane: False skips the plane search (``plane`` None): a small crop around one
    object (the tracker's) has no table to find, and RANSAC would cost most of its time.
    """
    rng = rng or np.random.default_rng(0)
    pts = validate_cloud(points)
    T = validate_pose(camera_pose) if camera_pose is not None else None
    keep = crop(pts, workspace, T)
    raw = pts[keep] if len(keep) < len(pts) else pts
    vox, raw_voxel = voxel_centroids(raw, voxel_size)
    if len(vox) < MIN_POINTS:
        raise InvalidCloudError(
            f"the cloud covers only {len(vox)} voxels of {voxel_size * 1000:.0f} mm; "
            "it is too small to hold a graspable object"
        )
    # The voxels' KD-tree (unbalanced: half the build time, the same neighbours) and the
    # view's bounds need neither plane nor normals: built on background threads meanwhile.
    tree = background(functools.partial(cKDTree, vox, balanced_tree=False))
    view = background(view_bounds, pts) if support_plane else None
    cam = np.zeros(3, np.float32)
    up = None if T is None else T[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    plane = fit_support_plane(vox, cam, up, rng) if support_plane else None
    normals = np.empty_like(vox)
    if plane is not None:
        on_plane = np.abs(vox @ plane[:3].astype(np.float32) + np.float32(plane[3])) < 0.006
        # The plane's own normal is exact on the table, and estimating normals only on the rest
        # keeps table points out of object-base neighbourhoods (and is most of the speed-up).
        normals[on_plane] = plane[:3].astype(np.float32)
        off = ~on_plane
        if off.sum() >= 3:
            normals[off] = estimate_normals(vox[off], cam)
        else:
            normals[off] = plane[:3].astype(np.float32)
    else:
        on_plane = np.zeros(len(vox), bool)
        normals = estimate_normals(vox, cam)
    return SceneCloud(
        points=vox,
        normals=normals,
        on_plane=on_plane,
        plane=plane,
        raw_points=raw,
        raw_voxel=raw_voxel,
        camera_position=cam,
        up=up,
        tree=tree.result(),
        voxel_size=voxel_size,
        # Only a cloud that holds a support plane is taken for a whole camera view.
        view=view.result() if plane is not None else None,
    )


def object_points_mask(scene: SceneCloud, min_height: float = 0.004) -> np.ndarray:
    """(N,) bool: voxel points that may belong to objects (off the plane, above it)."""
    if scene.plane is None:
        return np.ones(len(scene.points), bool)
    h = scene.points @ scene.plane[:3].astype(np.float32) + np.float32(scene.plane[3])
    return (~scene.on_plane) & (h > min_height)


def object_segments(scene: SceneCloud, link: float = 0.012) -> np.ndarray:
    """(N,) int64 segment label of each voxel point: object points (``object_points_mask``)
    closer than ``link`` (metres) are one segment; -1 off the objects.

    A segment is an object, or a pile of touching objects: what a grasp on it lifts. Stray
    voxels (segments under ``MIN_SEGMENT`` voxels: a rim seen edge-on, a point just above the
    table) join the nearest larger segment within ``3 link``.
    """
    obj = np.flatnonzero(object_points_mask(scene))
    labels = np.full(len(scene.points), -1, np.int64)
    if len(obj) == 0:
        return labels
    pts = scene.points[obj]
    # the pairs are a set (their order does not reach the labels): an unbalanced tree will do
    pairs = cKDTree(pts, balanced_tree=False).query_pairs(link, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs), bool), (pairs[:, 0], pairs[:, 1])), (len(obj),) * 2)
    seg = connected_components(graph, directed=False)[1]
    stray = np.bincount(seg)[seg] < MIN_SEGMENT
    if stray.any() and not stray.all():
        big = np.flatnonzero(~stray)
        dist, near = cKDTree(pts[big]).query(pts[stray], distance_upper_bound=3 * link)
        found = np.isfinite(dist)
        seg[np.flatnonzero(stray)[found]] = seg[big[near[found]]]
    labels[obj] = seg
    return labels


def surface_points(
    scene: SceneCloud, index: np.ndarray, radius: float = 0.015, min_count: int = 5
) -> np.ndarray:
    """(K,) bool: the voxel points ``index`` (K,) have at least ``min_count`` voxel points
    (themselves included) within ``radius`` (m): a surface, not isolated speckle. The
    ``min_count``-th nearest neighbour within a bound settles it (a third of the time of
    counting every point in the ball: the search stops at the count)."""
    if len(index) == 0:
        return np.zeros(0, bool)
    # query's bound is strict, the ball's inclusive: the next float up makes them agree
    bound = float(np.nextafter(radius, np.inf))
    dist, _ = scene.tree.query(scene.points[index], k=min_count, distance_upper_bound=bound)
    return np.isfinite(dist.reshape(len(index), -1)[:, -1])


def select_seeds(scene: SceneCloud, num_seeds: int, rng: np.random.Generator) -> np.ndarray:
    """(M,) int64 indices of grasp points: uniform over object voxels (already a uniform grid).

    Isolated voxels (fewer than 4 neighbours within 1.5 cm) are sensor speckle, not surfaces.
    """
    cand = np.flatnonzero(object_points_mask(scene))
    if len(cand) == 0:
        return cand.astype(np.int64)
    cand = cand[surface_points(scene, cand)]
    if len(cand) > num_seeds:
        cand = np.sort(rng.choice(cand, num_seeds, replace=False))
    return cand.astype(np.int64)
