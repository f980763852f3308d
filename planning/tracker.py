"""Grasp tracking across frames by the similarity of circular antipodal representations.

The paper's reactive grasping (docs/design.md §14): a track starts from a plan's grasp and the
representation of its seed, an A×D grid of (antipodal score, width) over in-plane angles and
depths. Each new frame:

1. predict where the grasp is from a motion model (alpha-beta filters on the grasp point and on
   the grasp frame's rotation, world frame, per frame);
2. crop the raw cloud to a ball around the prediction *before* any voxelising or normals, so the
   cost does not grow with the scene, and preprocess only that crop;
3. represent seeds within a search radius of the prediction;
4. build the correspondence matrix between the tracked representation and every candidate seed
   under every circular shift of the angle axis (an in-plane turn of the object about the
   approach is a shift along that axis); the best shift per seed is its in-plane rotation,
   refined below one angle step by a parabola through its neighbours;
5. gate it by distance from the predicted point and by the angle to the predicted rotation, take
   the most similar, and update the filters. The hand's configuration (type, pre-shape, wrist in
   the grasp frame) stays the one the plan chose, so the posture never jumps while servoing.

Nothing similar near the prediction (the object left the view, or was taken away) marks the
track ``lost``; it keeps predicting, widens its search each lost frame, and re-acquires when a
candidate is similar enough again.

Frames: the world frame is the camera pose's (``camera_pose``, camera → world) when the cloud
comes with one, else the first camera frame; clouds are in their camera frame. Metres, radians;
motion-model velocities are per frame.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from multigrasp.errors import InvalidParameterError, MultigraspError
from multigrasp.hands.hand import Hand
from multigrasp.models.representation.base import grasp_rotation
from multigrasp.planning.grasps import GraspArray
from multigrasp.planning.preprocess import (
    Workspace,
    ball_crop,
    crop,
    preprocess,
    surface_points,
    validate_cloud,
    validate_pose,
)


class NoGraspToTrackError(MultigraspError):
    """The first frame's plan returned no grasp, so there is nothing to track."""

    code = "no_grasp"
    status = 422


@dataclass(frozen=True)
class TrackerConfig:
    """How a track searches, matches and filters (metres, radians, per frame).

    Attributes:
        seed_radius: seeds are taken within this of the predicted grasp point.
        search_growth: added to the seed radius per lost frame (re-acquisition).
        max_search_radius: the widest search.
        max_seeds: representation seeds per frame at most (the nearest half, then a draw).
        gate_distance: candidates farther than this from the prediction (plus the search
            growth while lost) are not associated.
        gate_angle: nor those whose grasp frame turns more than this from the prediction.
        sigma_distance, sigma_angle: Gaussian weights of distance and angle in the choice.
        sigma_distance_guess, gate_distance_guess: the distance weight and gate when ICP did
            not measure the motion (the prediction is then only constant velocity).
        crop_margin: the crop reaches this much farther than the seeds (ICP may move the
            prediction), and without ICP the seeds do too.
        min_similarity: below it the best candidate is not the tracked grasp: ``lost``.
        reacquire_similarity: a lost track re-acquires at this similarity or above.
        alpha, beta: position filter gains; alpha_rot, beta_rot: rotation filter gains.
        template_rate: how fast the tracked representation follows a matched one (0: never),
            so a slowly changing partial view does not wear the similarity down.
        lost_damping: velocity kept per lost frame.
        lost_after: frames in a row without a similar candidate before the track is reported
            lost (one noisy frame is not a lost object); meanwhile it follows the prediction.
        voxel_size: the crop's voxel (m), the planner's 5 mm.
        association: ``"similarity"`` (the method above) or ``"nearest"``, the related work's
            baseline: the candidate grasp nearest the last one in pose (translation / 1 cm +
            angle / 0.2 rad), no representation match, no motion model, lost only when no
            candidate lies within the gates.
        patch_radius: the surface patch around the grasp point (a keyframe) that ICP
            (point-to-plane, Open3D) registers to each frame from the constant-velocity
            guess: the motion model's prediction.
        icp_distance: ICP's correspondence distance (m), after a first pass at
            icp_coarse_distance; icp_fitness: the share of the patch that must find a
            correspondence for the ICP motion to count.
        keyframe_frames: the registered keyframe (the patch, in the grasp frame) is renewed
            after this many tracked frames.
        anchor_fitness: the first frame's keyframe refines the registration (undoing drift)
            where at least this share of it still corresponds.
        alpha_icp, alpha_inplane_icp: position gain, and gain on the in-plane turn (about the
            approach) only, of the association when ICP measured the motion (it is sharper
            than the 5 mm seed grid and the 15° angle steps, except about a flat face's normal
            or a cylinder's axis); without ICP, alpha and alpha_rot apply.
        avoid_distance: with ``Tracker.start(avoid=...)`` (e.g. the points of the person's
            hand in a hand-over), the first grasp is the best one whose grasp point lies at
            least this far (m) from all of them.
    """

    seed_radius: float = 0.02
    search_growth: float = 0.02
    max_search_radius: float = 0.08
    max_seeds: int = 64
    gate_distance: float = 0.03
    gate_angle: float = float(np.deg2rad(60.0))
    sigma_distance: float = 0.006
    sigma_distance_guess: float = 0.02
    crop_margin: float = 0.03
    gate_distance_guess: float = 0.05
    sigma_angle: float = float(np.deg2rad(35.0))
    min_similarity: float = 0.5
    reacquire_similarity: float = 0.6
    alpha: float = 0.85
    beta: float = 0.4
    alpha_rot: float = 0.7
    beta_rot: float = 0.2
    template_rate: float = 0.1
    lost_damping: float = 0.5
    lost_after: int = 2
    voxel_size: float = 0.005
    association: str = "similarity"
    patch_radius: float = 0.06
    icp_distance: float = 0.012
    icp_coarse_distance: float = 0.04
    keyframe_frames: int = 3
    anchor_fitness: float = 0.85
    avoid_distance: float = 0.02
    icp_fitness: float = 0.6
    alpha_icp: float = 0.15
    alpha_inplane_icp: float = 0.0

    def __post_init__(self) -> None:
        if not 0 < self.seed_radius <= self.max_search_radius:
            raise InvalidParameterError("need 0 < seed_radius <= max_search_radius")
        if self.max_seeds < 1:
            raise InvalidParameterError("max_seeds must be >= 1")
        if self.association not in ("similarity", "nearest"):
            raise InvalidParameterError("association must be 'similarity' or 'nearest'")
        if not 0.0 <= self.min_similarity <= self.reacquire_similarity <= 1.0:
            raise InvalidParameterError("need 0 <= min_similarity <= reacquire_similarity <= 1")


@dataclass
class TrackUpdate:
    """One frame's answer.

    Attributes:
        grasps: the tracked grasp as a one-row GraspArray in this frame's camera frame (the
            prediction when lost).
        similarity: of the associated candidate to the tracked representation, in [0, 1]
            (the best one seen when lost, 0 when there was none).
        lost: nothing similar near the prediction.
        motion: (4,4) world-frame motion of the target since the previous frame.
        rotation: in-plane rotation (rad) of the matched representation against the tracked
            one, the circular shift times π/A (refined); 0 when lost.
        timing_ms: per stage and total.
    """

    grasps: GraspArray
    similarity: float
    lost: bool
    motion: np.ndarray
    rotation: float
    timing_ms: dict[str, float]


@dataclass
class Track:
    """The state of one tracked grasp (see the module docstring).

    Attributes:
        hand: the hand of the plan.
        grasp: the plan's grasp (one row, camera frame of the first frame): type, postures,
            width, depth and cell stay these.
        template: (A,D,2) the tracked representation, angle axis in the first frame's terms.
        angle_index: the tracked cell's angle a₀ in the template.
        depth_index: its depth d.
        wrist_in_grasp, pregrasp_in_grasp: (4,4) the wrist poses in the grasp frame.
        pose: (4,4) the grasp frame in the world now (filtered).
        velocity: (3,) m per frame; spin: (3,) rotation vector per frame (world).
        camera_pose: (4,4) the last camera → world.
        lost, lost_frames: whether the last frame lost it, and for how many frames in a row.
        misses: frames in a row without a similar candidate.
        frames: updates so far.
    """

    hand: Hand
    grasp: GraspArray
    template: np.ndarray
    angle_index: int
    depth_index: int
    wrist_in_grasp: np.ndarray
    pregrasp_in_grasp: np.ndarray
    pose: np.ndarray
    camera_pose: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    spin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    lost: bool = False
    lost_frames: int = 0
    misses: int = 0
    frames: int = 0
    #: the keyframe: (P,3) points and normals of the surface around the grasp, in the grasp
    #: frame (so it moves with the track), and the frames since it was taken
    patch: tuple[np.ndarray, np.ndarray] | None = None
    patch_age: int = 0
    anchor: tuple[np.ndarray, np.ndarray] | None = None  #: the first frame's keyframe

    def predicted(self) -> np.ndarray:
        """(4,4) the grasp frame in the world one frame ahead (constant velocity and spin)."""
        T = np.eye(4)
        T[:3, :3] = Rotation.from_rotvec(self.spin).as_matrix() @ self.pose[:3, :3]
        T[:3, 3] = self.pose[:3, 3] + self.velocity
        return T

    def grasps_in(self, pose: np.ndarray, camera_pose: np.ndarray) -> GraspArray:
        """The tracked grasp at world grasp frame ``pose`` (4,4), as a one-row GraspArray in
        the camera frame of ``camera_pose`` (4,4, camera → world)."""
        G = np.linalg.inv(camera_pose) @ pose
        out = self.grasp.take(np.arange(1))
        out.rotation[0] = G[:3, :3].astype(out.rotation.dtype)
        out.translation[0] = G[:3, 3].astype(out.translation.dtype)
        out.wrist[0] = G @ self.wrist_in_grasp
        out.pregrasp[0] = G @ self.pregrasp_in_grasp
        return out


def circular_similarity(template: np.ndarray, features: np.ndarray) -> np.ndarray:
    """The correspondence matrix of a tracked representation against candidates.

    Args:
        template: (A,D,2) the tracked seed's features (score, width / max width), in [0, 1].
        features: (M,A,D,2) the candidates'.

    Returns:
        (M,A) float32 similarity in [0, 1] of candidate m to the template turned by k angle
        steps (k·π/A about the approach), ``roll(template, k, axis=0)``: the mean of the
        scores' Bray–Curtis similarity 1 − Σ|s − s'| / (Σs + Σs') and of 1 − the mean width
        difference. The scores' term is relative, so a surface with no grasp (a bare table,
        the space an object left) scores near 0 there however similar its widths are.
    """
    A = template.shape[0]
    # a neighbouring angle or depth cell is half the same: a view that changes a little moves
    # a score by a cell, and an unblurred comparison would take that for a different surface
    template, features = _blur(template[None])[0], _blur(features)
    shifted = np.stack([np.roll(template, k, axis=0) for k in range(A)])  # (K=A,A,D,2)
    diff = np.abs(features[:, None] - shifted[None])  # (M,K,A,D,2)
    mass = features[..., 0].sum(axis=(1, 2))[:, None] + template[..., 0].sum()  # (M,1)
    scores = 1.0 - diff[..., 0].sum(axis=(2, 3)) / np.maximum(mass, 1e-6)
    widths = 1.0 - diff[..., 1].mean(axis=(2, 3))
    return np.clip(0.5 * (scores + widths), 0.0, 1.0).astype(np.float32)


def _blur(f: np.ndarray) -> np.ndarray:
    """(M,A,D,2) features smoothed by [1/4, 1/2, 1/4] along the angle axis (circular) and
    along depth (ends repeated)."""
    f = 0.5 * f + 0.25 * (np.roll(f, 1, axis=1) + np.roll(f, -1, axis=1))
    lo = np.concatenate([f[:, :, :1], f[:, :, :-1]], axis=2)
    hi = np.concatenate([f[:, :, 1:], f[:, :, -1:]], axis=2)
    return 0.5 * f + 0.25 * (lo + hi)


def refine_shift(sim: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Sub-step shifts: the vertex of the parabola through the similarities at k−1, k, k+1
    (circular), in (−0.5, 0.5) steps. sim: (M,A); k: (M,) int best shifts. Returns (M,)."""
    m = np.arange(len(k))
    A = sim.shape[1]
    left, mid, right = sim[m, (k - 1) % A], sim[m, k], sim[m, (k + 1) % A]
    curve = left - 2.0 * mid + right
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(curve < -1e-9, 0.5 * (left - right) / curve, 0.0)
    return np.clip(off, -0.49, 0.49)


def _angle_between(R0: np.ndarray, R1: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) between rotations (...,3,3) and (3,3)."""
    tr = np.einsum("...ij,ij->...", R0, R1)
    return np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))


def _in_frame(patch: tuple[np.ndarray, np.ndarray], pose: np.ndarray):
    """(points, normals) (P,3) expressed in the frame of ``pose`` (4,4), i.e. inv(pose)·x."""
    inv = np.linalg.inv(pose)
    return patch[0] @ inv[:3, :3].T + inv[:3, 3], patch[1] @ inv[:3, :3].T


_TWIN = np.diag([1.0, -1.0, -1.0])  # half a turn about the approach: the same parallel grasp


class Tracker:
    """Starts and updates tracks over one planner (thread-safe across tracks; one track's
    updates must not run concurrently).

    Args:
        planner: the ``Planner`` whose plan starts a track and whose representation model
            represents the candidates (default: a new one).
        config: a :class:`TrackerConfig`.
    """

    def __init__(self, planner=None, config: TrackerConfig | None = None):
        if planner is None:
            from multigrasp.planning.planner import Planner

            planner = Planner()
        self.planner = planner
        self.config = config or TrackerConfig()
        # the planner's model, on one thread: a few dozen seeds do not pay for a thread pool
        self.representation = copy.copy(planner.representation)
        self.representation.num_threads = 1

    # ------------------------------------------------------------------ start
    def start(
        self,
        points,
        *,
        hand: str | dict | Hand = "inspire",
        camera_pose=None,
        workspace: dict | Workspace | None = None,
        target=None,
        avoid=None,
        **plan_options,
    ) -> Track:
        """Plan on the first frame and track the best grasp, or the one nearest ``target``.

        Args:
            points: (N,3) m, camera frame.
            hand: as ``Planner.plan``.
            camera_pose: (4,4) camera → world, or None (the world is this camera frame).
            workspace: a box (world frame with a camera pose), cropped before planning.
            target: (3,) a point (m, camera frame) to grasp near, or None for the best grasp.
            avoid: (M,3) points (m, camera frame) not to grasp at (the person's hand in a
                hand-over: a segmenter's mask); grasp points within
                ``config.avoid_distance`` of any are passed over. They stay in the cloud, so
                the plan's collision check still sees them.
            plan_options: more ``Planner.plan`` options (top_k is raised for a target or
                ``avoid``).

        The plan runs in the camera frame, without the pose, so candidates approach along the
        camera's view (an eye-in-hand camera looks where the hand goes) rather than from above.

        Raises:
            NoGraspToTrackError: the plan returned nothing.
        """
        pts = validate_cloud(points)
        T = np.eye(4) if camera_pose is None else validate_pose(camera_pose)
        if workspace is not None:
            if isinstance(workspace, dict):
                workspace = Workspace.from_bounds(workspace.get("min"), workspace.get("max"))
            pts = pts[crop(pts, workspace, T if camera_pose is not None else None)]
        if target is not None:
            target = np.asarray(target, np.float64).reshape(-1)
            if target.shape != (3,) or not np.isfinite(target).all():
                raise InvalidParameterError("target must be a finite 3-vector (m)")
            plan_options.setdefault("top_k", 20)
        if avoid is not None:
            avoid = np.asarray(avoid, np.float32)
            if avoid.ndim != 2 or avoid.shape[1] != 3 or not np.isfinite(avoid).all():
                raise InvalidParameterError("avoid must be finite (M,3) points (m)")
            plan_options.setdefault("top_k", 50)  # the best grasps may all be on the hand
        result = self.planner.plan(pts, hand=hand, **plan_options)
        grasps = result.grasps
        keep = np.ones(len(grasps), bool)
        if avoid is not None and len(avoid) and len(grasps):
            gap = cKDTree(avoid).query(grasps.translation)[0]
            keep = gap >= self.config.avoid_distance
        if not keep.any():
            raise NoGraspToTrackError("the first frame's plan returned no grasp to track")
        idx = np.flatnonzero(keep)
        k = int(idx[0])  # grasps come best first
        if target is not None:
            k = int(idx[np.argmin(np.linalg.norm(grasps.translation[idx] - target, axis=1))])
        g = grasps.take(np.array([k]))
        G = np.eye(4)
        G[:3, :3], G[:3, 3] = g.rotation[0], g.translation[0]
        G_inv = np.linalg.inv(G)
        track = Track(
            hand=result.hand,
            grasp=g,
            template=g.features[0].astype(np.float32).copy(),
            angle_index=int(g.angle_index[0]),
            depth_index=int(g.depth_index[0]),
            wrist_in_grasp=G_inv @ g.wrist[0],
            pregrasp_in_grasp=G_inv @ g.pregrasp[0],
            pose=T @ G,
            camera_pose=T,
        )
        scene = self._local_scene(pts, T, track.pose[:3, 3], self.config.seed_radius)
        if scene is not None:
            track.patch = _in_frame(self._patch(scene, T, track.pose[:3, 3]), track.pose)
            track.anchor = track.patch
        return track

    # ------------------------------------------------------------------ update
    def update(self, track: Track, points, camera_pose=None) -> TrackUpdate:
        """Follow ``track`` into a new frame (see the module docstring).

        Args:
            points: (N,3) m, this frame's camera frame.
            camera_pose: (4,4) camera → world now; None keeps the last one (a fixed camera).
        """
        timing: dict[str, float] = {}
        t0 = t = time.perf_counter()

        def lap(name: str) -> None:
            nonlocal t
            now = time.perf_counter()
            timing[name] = (now - t) * 1000.0
            t = now

        cfg = self.config
        pts = validate_cloud(points)
        if camera_pose is not None:
            track.camera_pose = validate_pose(camera_pose)
        cam = track.camera_pose
        prev = track.pose.copy()
        nearest = cfg.association == "nearest"
        pred = prev if nearest else track.predicted()
        growth = cfg.search_growth * track.lost_frames
        radius = min(cfg.seed_radius + growth, cfg.max_search_radius)
        gate = cfg.gate_distance + growth
        # the crop also holds where ICP may move the prediction, with the representation's
        # reach around it: a neighbourhood cut by the crop would look like another surface
        scene = self._local_scene(pts, cam, pred[:3, 3], radius + cfg.crop_margin)
        lap("crop")
        icp = False
        if scene is not None and track.patch is not None and not track.lost and not nearest:
            # the keyframe placed at the prediction, registered to this frame: an absolute
            # fit each frame, so registration errors do not add up frame after frame
            current = self._patch(scene, cam, pred[:3, 3])
            moved = self._icp(_in_frame(track.patch, np.linalg.inv(pred)), current, np.eye(4))
            if moved is not None:
                pred, icp = moved @ pred, True
                # then the first frame's keyframe, where it still overlaps: no drift at all
                if track.anchor is not None:
                    again = self._icp(
                        _in_frame(track.anchor, np.linalg.inv(pred)), current, np.eye(4), fine=True
                    )
                    if again is not None:
                        pred = again @ pred
        lap("icp")
        # a prediction ICP measured is sharp; a constant-velocity guess is not
        sigma = cfg.sigma_distance if icp or nearest else cfg.sigma_distance_guess
        if not icp and not nearest:
            gate = max(gate, cfg.gate_distance_guess)
            radius = min(radius + cfg.crop_margin, cfg.max_search_radius)
        match = None
        if scene is not None:
            match = self._match(track, scene, cam, pred, radius, gate, sigma)
        lap("representation")
        similarity = 0.0 if match is None else match[0]
        threshold = cfg.reacquire_similarity if track.lost else cfg.min_similarity
        if nearest:
            threshold = 0.0
        track.frames += 1
        if match is None or similarity < threshold:
            track.misses += 1
            track.lost = track.lost or track.misses >= cfg.lost_after
            track.lost_frames += int(track.lost)
            if track.lost:
                track.velocity = track.velocity * cfg.lost_damping
                track.spin = track.spin * cfg.lost_damping
            track.pose = pred
            rotation = 0.0
        else:
            _, R_meas, t_meas, rotation, aligned = match
            if nearest:  # the nearest candidate is the new grasp, as it is
                track.pose = np.eye(4)
                track.pose[:3, :3], track.pose[:3, 3] = R_meas, t_meas
            else:
                self._filter(track, prev, pred, R_meas, t_meas, icp)
            if cfg.template_rate > 0:
                r = cfg.template_rate
                track.template = ((1 - r) * track.template + r * aligned).astype(np.float32)
            track.lost = False
            track.lost_frames = 0
            track.misses = 0
            track.patch_age += 1
            if track.patch is None or (icp and track.patch_age >= cfg.keyframe_frames):
                # a new keyframe now and then, as the view of the object changes
                track.patch = _in_frame(self._patch(scene, cam, track.pose[:3, 3]), track.pose)
                track.patch_age = 0
        lap("filter")
        motion = track.pose @ np.linalg.inv(prev)
        timing["total"] = (time.perf_counter() - t0) * 1000.0
        return TrackUpdate(
            grasps=track.grasps_in(track.pose, cam),
            similarity=float(np.clip(similarity, 0.0, 1.0)),
            lost=track.lost,
            motion=motion,
            rotation=float(rotation),
            timing_ms=timing,
        )

    def _local_scene(self, pts: np.ndarray, cam: np.ndarray, point: np.ndarray, radius: float):
        """The preprocessed crop (``SceneCloud``, camera frame) of the raw points ``pts`` (N,3)
        around the world ``point`` (3,), wide enough for the representation of seeds within
        ``radius`` of it; None when too little is there to be a surface."""
        world_to_cam = np.linalg.inv(cam)
        p = (world_to_cam[:3, :3] @ point + world_to_cam[:3, 3]).astype(np.float32)
        reach = radius + float(self.representation.radius) + 2 * self.config.voxel_size
        local = pts[ball_crop(pts, p, reach)]
        if len(local) < 30:
            return None
        try:
            return preprocess(local, voxel_size=self.config.voxel_size, support_plane=False)
        except MultigraspError:  # too few points left to be a surface
            return None

    def _patch(self, scene, cam: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(P,3) points and normals, world frame, of the surface within ``patch_radius`` of
        the world ``point`` (3,)."""
        world_to_cam = np.linalg.inv(cam)
        p = world_to_cam[:3, :3] @ point + world_to_cam[:3, 3]
        # a static table in the patch does not hold back an object sliding on it:
        # point-to-plane residuals on a plane do not see motion along it
        idx = np.asarray(scene.tree.query_ball_point(p, self.config.patch_radius), np.int64)
        R, t = cam[:3, :3], cam[:3, 3]
        pts = scene.points[idx].astype(np.float64) @ R.T + t
        return pts, scene.normals[idx].astype(np.float64) @ R.T

    def _icp(self, source, target, init: np.ndarray, fine: bool = False) -> np.ndarray | None:
        """(4,4) world rigid motion taking the previous patch ``source`` onto this frame's
        ``target`` (each (points, normals)), point-to-plane ICP from ``init``; None when too
        little of the patch corresponds (it left, or changed beyond recognition)."""
        import open3d as o3d

        cfg = self.config
        if len(source[0]) < 20 or len(target[0]) < 20:
            return None
        src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source[0]))
        tgt = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target[0]))
        tgt.normals = o3d.utility.Vector3dVector(target[1])
        reg = o3d.pipelines.registration
        # coarse to fine: a hand moves an object several centimetres between frames, farther
        # than the fine correspondence distance reaches from the constant-velocity guess
        T = np.asarray(init, np.float64)
        stages = (cfg.icp_distance,) if fine else (cfg.icp_coarse_distance, cfg.icp_distance)
        for distance in stages:
            result = reg.registration_icp(
                src,
                tgt,
                distance,
                T,
                reg.TransformationEstimationPointToPlane(),
                reg.ICPConvergenceCriteria(max_iteration=15),
            )
            T = np.asarray(result.transformation, np.float64)
        if result.fitness < (cfg.anchor_fitness if fine else cfg.icp_fitness):
            return None
        return np.asarray(result.transformation, np.float64)

    def _match(self, track: Track, scene, cam, pred, radius: float, gate: float, sigma: float):
        """(similarity, R (3,3) world, t (3,) world, in-plane rotation (rad), aligned (A,D,2)
        features of the match in the template's angle terms) of the best gated candidate
        near the prediction ``pred`` (4,4, world), or None when there is no candidate."""
        cfg = self.config
        world_to_cam = np.linalg.inv(cam)
        p_cam = world_to_cam[:3, :3] @ pred[:3, 3] + world_to_cam[:3, 3]
        # every surface near the prediction is a candidate, the crop's "support plane" too:
        # in a crop that small it is as often the tracked object's own face as a table
        near = np.asarray(scene.tree.query_ball_point(p_cam, radius), np.int64)
        if len(near):
            # sensor speckle is not a surface (as the planner's seeds)
            near = near[surface_points(scene, near)]
        if len(near) == 0:
            return None
        if len(near) > cfg.max_seeds:
            dist = np.linalg.norm(scene.points[near] - p_cam, axis=1)
            order = np.argsort(dist, kind="stable")
            half = cfg.max_seeds // 2
            rng = np.random.default_rng(track.frames)
            rest = rng.choice(order[half:], cfg.max_seeds - half, replace=False)
            near = near[np.sort(np.concatenate([order[:half], rest]))]
        rep = self.representation.represent(scene.points, scene.normals, near, tree=scene.tree)
        feats = rep.features()  # (M,A,D,2)
        sim = circular_similarity(track.template, feats)  # (M,K)
        M, A = sim.shape
        # every seed's grasp frame under every shift, in the world, the twin nearest the
        # predicted rotation (the representation is a half turn periodic, the hand is not)
        R_pred = pred[:3, :3]
        cam_R = cam[:3, :3]
        k_all = np.arange(A)
        angles = (track.angle_index + k_all) * np.pi / A  # (K,)
        views = np.repeat(rep.views, A, axis=0)
        R = grasp_rotation(views, np.tile(angles, M)).astype(np.float64).reshape(M, A, 3, 3)
        R = np.einsum("ij,mkjl->mkil", cam_R, R)
        ang = _angle_between(R, R_pred)
        ang_twin = _angle_between(R @ _TWIN, R_pred)
        twin = ang_twin < ang
        ang = np.minimum(ang, ang_twin)
        pos = rep.points.astype(np.float64) @ cam_R.T + cam[:3, 3]  # (M,3) world
        dist = np.linalg.norm(pos - pred[:3, 3], axis=1)
        ok = (dist[:, None] <= gate) & (ang <= cfg.gate_angle)
        if not ok.any():
            return None
        weight = np.exp(-0.5 * (dist[:, None] / sigma) ** 2)
        weight = weight * np.exp(-0.5 * (ang / cfg.sigma_angle) ** 2)
        # the tracked cell must still be a grasp there: its score, at the shifted angle
        cell = rep.scores[:, (track.angle_index + k_all) % A, track.depth_index] > 0  # (M,K)
        if cfg.association == "nearest":
            good = rep.scores[:, (track.angle_index + k_all) % A, track.depth_index] >= 0.3
            if not (ok & good).any():
                return None
            cost = dist[:, None] / 0.01 + ang / 0.2
            choice = np.where(ok & good, -cost, -np.inf)
        else:
            choice = np.where(ok & cell, sim * weight, -1.0)
            if choice.max() < 0:
                choice = np.where(ok, sim * weight, -1.0)
        m, k = np.unravel_index(int(np.argmax(choice)), choice.shape)
        frac = float(refine_shift(sim[m : m + 1], np.array([k]))[0])
        theta = (track.angle_index + k + frac) * np.pi / A
        R_best = grasp_rotation(rep.views[m : m + 1], np.array([theta]))[0].astype(np.float64)
        R_best = cam_R @ R_best
        if twin[m, k]:
            R_best = R_best @ _TWIN
        aligned = np.roll(feats[m], -k, axis=0)
        shift = k if k <= A // 2 else k - A
        return float(sim[m, k]), R_best, pos[m], (shift + frac) * np.pi / A, aligned

    def _filter(
        self, track: Track, prev: np.ndarray, pred: np.ndarray, R_meas, t_meas, icp: bool
    ) -> None:
        """Alpha-beta update of position/velocity and rotation/spin from one association
        (R_meas (3,3), t_meas (3,), world) against the prediction ``pred`` (4,4); with an ICP
        prediction the gains drop to ``alpha_icp`` and the velocities follow the measured
        motion since ``prev`` (4,4)."""
        cfg = self.config
        a_t, a_r = (cfg.alpha_icp, 0.0) if icp else (cfg.alpha, cfg.alpha_rot)
        r = t_meas - pred[:3, 3]
        t_new = pred[:3, 3] + a_t * r
        res = Rotation.from_matrix(R_meas @ pred[:3, :3].T).as_rotvec()
        if icp:
            # the registration fixes the approach well but not always the turn about it (a
            # flat face, a cylinder): that turn is what the circular shift measures
            approach = pred[:3, 0]
            res = cfg.alpha_inplane_icp * (res @ approach) * approach
        else:
            res = a_r * res
        R_new = Rotation.from_rotvec(res).as_matrix() @ pred[:3, :3]
        if icp:  # the velocities of the measured motion, not of the noisier association
            step = Rotation.from_matrix(pred[:3, :3] @ prev[:3, :3].T).as_rotvec()
            track.velocity = 0.5 * track.velocity + 0.5 * (pred[:3, 3] - prev[:3, 3])
            track.spin = 0.5 * track.spin + 0.5 * step
        else:
            track.velocity = track.velocity + cfg.beta * r
            track.spin = track.spin + cfg.beta_rot * res
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R_new, t_new
        track.pose = T


__all__ = [
    "NoGraspToTrackError",
    "Track",
    "TrackUpdate",
    "Tracker",
    "TrackerConfig",
    "circular_similarity",
    "refine_shift",
]
