"""Simulated human-to-robot hand-over (the paper's dynamic scenes, docs/design.md §14).

A scripted "human hand", a mocap body welded to the object (its grip), carries the object along
a smooth random path at human speeds (moves of 4-12 cm at 0.08-0.25 m/s with turns of up to
35°, pauses, then a slow final approach of 5-10 cm at 3-5 cm/s and a hold with a slight
tremor; it goes on holding while the fingers close). Its palm is a box under the object's far
half (a person offering an object holds it by the end away from the receiver) that the camera
sees and the robot's fingers hit; the first plan passes over grasps on it (the palm's points
stand for a hand segmenter's mask: ``Tracker.start(avoid=...)``).
The camera rides on the wrist (L515-like: 640×480 at 70°×55°, streamed at half resolution,
near range 0.1 m), and the robot hand is not rendered (a real system filters its own fingers
out of the cloud). The arm is the floating wrist of ``sim.physics``, driven through the
executor's own guard and hand-over phases (``client.robots.handover``): it servoes to the
tracked pre-grasp pose, then along the approach to the tracked grasp pose (the whole pose,
predicted over the latency from each frame's capture time), and closes when aligned and still;
the human lets go once the hand has closed; success = the object is still in the hand after
the lift and shake of ``sim.trial`` (MuJoCo decides).

Perception: every ``frame_dt`` the wrist camera renders a frame; the method's answer arrives
``latency`` seconds later (sim time): ``"similarity"`` (``planning.tracker``), ``"nearest"``
(nearest pose between adjacent frames, the related work's association) or ``"replan"`` (a full
plan every frame, its best grasp, no association; its latency is a plan's). Deterministic under
the seed: latencies are fixed per method, not measured.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from multigrasp.client.robots.handover import (
    GuardLimits,
    HandoverConfig,
    HandoverController,
    ServoGuard,
    pose_error,
)
from multigrasp.hands.hand import Hand, get_hand

from .camera import DepthCamera, DepthNoise, depth_to_cloud, look_at
from .mjcf import _quat
from .objects import CATEGORIES, SimObject, make_object, stable_poses
from .physics import SimWorld, world_mjcf
from .scenes import Scene, make_table
from .trial import TrialConfig, _held, _hold, _lift, _Runner, _Unstable

__all__ = [
    "METHODS",
    "HandoverSimConfig",
    "HandoverResult",
    "SimServoArm",
    "human_path",
    "run_handover",
    "wrist_camera",
]

METHODS = ("similarity", "nearest", "replan")
#: a diagnostic, not a method: the first grasp moved with the object's true pose each frame (with
#: the tracker's latency), so what still fails is the execution, not the tracking
ORACLE = "oracle"

#: the eye-in-hand camera's mount (wrist frame: +z toward the fingertips, +x the palm normal):
#: 3 cm behind the palm's back, looking where the Inspire's grasp points lie from the
#: pre-grasp to the grasp pose (about (0.11, 0.045, 0.19) and (0.05, 0.02, 0.12) m from it)
_MOUNT_POSITION = np.array([-0.03, 0.0, 0.02])
_MOUNT_AXIS = np.array([0.13, 0.04, 0.15])


def wrist_camera() -> np.ndarray:
    """(4,4) camera → wrist of the eye-in-hand camera (OpenCV axes: image down ≈ wrist +y)."""
    z = _MOUNT_AXIS / np.linalg.norm(_MOUNT_AXIS)
    y = np.array([0.0, 1.0, 0.0]) - z[1] * z
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([np.cross(y, z), y, z])
    T[:3, 3] = _MOUNT_POSITION
    return T


def l515_camera() -> DepthCamera:
    """An L515-like depth camera at half its 640×480 stream (70° × 55°), near range."""
    fx = 320.0 / math.tan(math.radians(35.0))
    fy = 240.0 / math.tan(math.radians(27.5))
    return DepthCamera(
        width=320, height=240, fx=fx / 2, fy=fy / 2, cx=160.0, cy=120.0, near=0.1, far=2.0,
        noise=DepthNoise(sigma_base=0.001, sigma_quad=0.001, edge_dropout=0.3),
    )  # fmt: skip


@dataclass(frozen=True)
class HandoverSimConfig:
    """One hand-over's setting (m, s, rad).

    Attributes:
        frame_dt: camera frame period; control_dt: the arm's servo period.
        latency: per method, the perception's answer delay (s): the tracker's budget, and a
            full plan's time on this machine for ``replan``.
        max_time: the hand-over's time limit from the first frame.
        height: where the human holds the object (m above the table).
        start_distance: the camera's distance to the object at the start.
        release_delay: the human lets go this long after the hand closed.
        limits, phases: the executor's guard limits and hand-over phases.
    """

    frame_dt: float = 0.1
    control_dt: float = 0.01
    latency: dict[str, float] = field(
        default_factory=lambda: {"similarity": 0.05, "nearest": 0.05, "replan": 1.0, ORACLE: 0.05}
    )
    max_time: float = 16.0
    height: float = 0.45
    start_distance: float = 0.42
    release_delay: float = 0.1
    limits: GuardLimits = field(default_factory=GuardLimits)
    phases: HandoverConfig = field(default_factory=HandoverConfig)
    trial: TrialConfig = field(default_factory=TrialConfig)


@dataclass
class HandoverResult:
    """One hand-over: its verdict, and the tracking error of every frame.

    Attributes:
        success: the object stayed in the hand through lift and shake.
        reason: ``ok``, ``no_grasp`` (the first plan found none), ``timeout`` (never closed),
            ``blocked`` (closed away from the grasp), ``empty``/``dropped`` (as ``sim.trial``),
            ``unstable``.
        category, name: the object's.
        errors: (F,) m, per frame while tracked, the distance from the tracked grasp point to
            where the first grasp point is on the moved object; angle_errors (F,) rad alike.
        lost_frames, frames: frames reported lost, and all frames.
        update_ms: wall-clock cost of each perception update.
        sim_time, wall_time: seconds.
    """

    success: bool
    reason: str
    category: str
    name: str
    errors: list[float] = field(default_factory=list)
    angle_errors: list[float] = field(default_factory=list)
    lost_frames: int = 0
    frames: int = 0
    update_ms: list[float] = field(default_factory=list)
    sim_time: float = 0.0
    wall_time: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)


class SimServoArm:
    """The simulator's arm twin as a ``ServoArm``: set-points go to the wrist's mocap target,
    which the force-limited wrist servo follows."""

    def __init__(self, world: SimWorld):
        self.world = world
        self.commands = 0

    def pose(self) -> np.ndarray:
        return self.world.wrist_pose()

    def servo(self, T: np.ndarray) -> None:
        d, k = self.world.data, self.world.target_mocap
        d.mocap_pos[k] = T[:3, 3]
        d.mocap_quat[k] = _quat(T[:3, :3])
        self.commands += 1

    def stop(self) -> None:
        self.servo(self.pose())


# ------------------------------------------------------------------------------ the human
def human_path(rng: np.random.Generator, start: np.ndarray, toward: np.ndarray):
    """The human hand's path: a function of time (s) → (4,4) world pose, from ``start``
    (4,4); the final approach goes along ``toward`` (3,) unit (to the robot).

    Moves of 4-12 cm in random directions at 0.08-0.25 m/s (half-cosine profiles), each with a
    turn of up to 35° about a random axis, 0.2-0.8 s pauses, then the slow approach and a hold
    with a 1-2 mm tremor. Returns (path, t_end) with t_end when the approach ends.
    """
    keys_t, keys_p, keys_R = [0.0], [start[:3, 3].copy()], [Rotation.from_matrix(start[:3, :3])]
    t = float(rng.uniform(0.2, 0.6))  # the human waits while the robot starts
    keys_t.append(t)
    keys_p.append(keys_p[-1])
    keys_R.append(keys_R[-1])
    for _ in range(int(rng.integers(2, 5))):
        d = rng.normal(size=3)
        d[2] *= 0.5  # people carry things more sideways than up and down
        d /= np.linalg.norm(d)
        dist = float(rng.uniform(0.04, 0.12))
        speed = float(rng.uniform(0.08, 0.25))
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        turn = Rotation.from_rotvec(axis * np.deg2rad(rng.uniform(-35.0, 35.0)))
        # stay in front of the robot: pull back toward the start when wandering off
        target = keys_p[-1] + dist * d
        target = start[:3, 3] + np.clip(target - start[:3, 3], -0.12, 0.12)
        t += max(0.5 * math.pi * dist / speed, 0.3)
        keys_t.append(t)
        keys_p.append(target)
        keys_R.append(turn * keys_R[-1])
        t += float(rng.uniform(0.2, 0.8))
        keys_t.append(t)
        keys_p.append(target)
        keys_R.append(keys_R[-1])
    dist = float(rng.uniform(0.05, 0.10))
    speed = float(rng.uniform(0.03, 0.05))
    t += 0.5 * math.pi * dist / speed
    keys_t.append(t)
    keys_p.append(keys_p[-1] + dist * toward)
    keys_R.append(keys_R[-1])
    times = np.array(keys_t)
    pos = np.array(keys_p)
    rots = Rotation.concatenate(keys_R)
    tremor_f = rng.uniform(1.0, 3.0, 3)
    tremor_a = rng.uniform(0.001, 0.002, 3)
    tremor_phase = rng.uniform(0, 2 * np.pi, 3)
    t_end = float(times[-1])

    def path(now: float) -> np.ndarray:
        T = np.eye(4)
        if now >= t_end:
            T[:3, :3] = rots[-1].as_matrix()
            ramp = min(1.0, (now - t_end) / 0.5)
            T[:3, 3] = pos[-1] + ramp * tremor_a * np.sin(2 * np.pi * tremor_f * now + tremor_phase)
            return T
        i = int(np.searchsorted(times, now, side="right")) - 1
        i = min(max(i, 0), len(times) - 2)
        span = times[i + 1] - times[i]
        s = 0.5 - 0.5 * math.cos(math.pi * (now - times[i]) / span) if span > 0 else 1.0
        T[:3, 3] = pos[i] + s * (pos[i + 1] - pos[i])
        T[:3, :3] = Slerp([0.0, 1.0], Rotation.concatenate([rots[i], rots[i + 1]]))(s).as_matrix()
        return T

    return path, t_end


def _palm(
    obj: SimObject, rest: np.ndarray, away: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(half extents (3,), centre (3,), rotation (3,3)) in the object frame of the human palm
    box holding the object in orientation ``rest`` (3,3, object → world): 9 × 8 × 2.5 cm,
    level, its long side along ``away`` (3,) unit (horizontal, from the robot to the person),
    under the object's far half and touching its lowest point there. A person offering an
    object holds it by the end away from the receiver and leaves the near end free for the
    receiver's hand; a palm under the whole object would be where the robot grasps."""
    v = obj.mesh.convex_hull.vertices @ rest.T
    half = np.array([0.045, 0.04, 0.0125])
    far = v[v @ away >= 0.0]
    low = (far if len(far) else v)[:, 2].min()
    centre_world = half[0] * away + np.array([0.0, 0.0, low - half[2] - 0.001])
    yaw = math.atan2(away[1], away[0])
    R_palm = Rotation.from_euler("z", yaw).as_matrix()
    return half, rest.T @ centre_world, rest.T @ R_palm


def _handover_xml(scene: Scene, hand: Hand, human: np.ndarray, palm: tuple) -> str:
    """world_mjcf plus the human hand: a mocap body at ``human`` (4,4, world) holding a palm
    box (seen by the camera, hit by the robot's fingers, not by the object), welded to obj0."""
    xml = world_mjcf(scene, hand)
    half, centre, rot = palm
    q = _quat(human[:3, :3])
    body = (
        f'<body name="human" mocap="true" pos="{_fmt(human[:3, 3])}" quat="{_fmt(q)}">'
        f'<geom name="human_palm" type="box" size="{_fmt(half)}" pos="{_fmt(centre)}" '
        f'quat="{_fmt(_quat(rot))}" contype="0" conaffinity="2" rgba="0.9 0.7 0.6 1"/></body>\n'
    )
    weld = '<weld name="grip" body1="human" body2="obj0" solref="0.02 1"/>\n'
    xml = xml.replace("<worldbody>\n", "<worldbody>\n" + body, 1)
    return xml.replace("<equality>\n", "<equality>\n" + weld, 1)


def _fmt(x) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.asarray(x).reshape(-1))


# ------------------------------------------------------------------------------ perception
class _Replan:
    """Re-planning every frame without association: the best grasp of each frame's plan."""

    def __init__(self, tracker):
        self.tracker = tracker

    def start(self, points, camera_pose, avoid=None):
        return self.tracker.start(points, camera_pose=camera_pose, avoid=avoid)

    def update(self, track, points, camera_pose, avoid=None):
        from multigrasp.errors import MultigraspError

        t0 = time.perf_counter()
        try:
            fresh = self.tracker.start(points, camera_pose=camera_pose, avoid=avoid)
        except MultigraspError:  # no grasp in this frame, or too little of a cloud
            track.lost = True
            return track, True, (time.perf_counter() - t0) * 1000.0
        fresh.frames = track.frames + 1
        return fresh, False, (time.perf_counter() - t0) * 1000.0


def run_handover(
    obj: SimObject,
    method: str,
    seed: int,
    tracker=None,
    hand: Hand | None = None,
    config: HandoverSimConfig | None = None,
    log: list | None = None,
) -> HandoverResult:
    """One hand-over of ``obj`` with perception ``method`` (``METHODS``), seeded ``seed``.

    ``tracker``: a ``planning.tracker.Tracker`` (its planner plans the first frame); the
    ``nearest`` method uses a copy with that association. ``log``: a list that gets one
    (t, phase, lost, similarity, error m, points within 3 cm of the true grasp point,
    wrist-to-pre-grasp m, guard's stop reason) per frame.
    """
    from multigrasp.planning.tracker import NoGraspToTrackError, Tracker, TrackerConfig

    if method not in (*METHODS, ORACLE):
        raise ValueError(f"method must be one of {METHODS} or {ORACLE!r}")
    cfg = config or HandoverSimConfig()
    hand = hand or get_hand("inspire")
    tracker = tracker or Tracker()
    if method == "nearest":
        tracker = Tracker(tracker.planner, replace(tracker.config, association="nearest"))
    elif method == "similarity" and tracker.config.association != "similarity":
        tracker = Tracker(tracker.planner, TrackerConfig())
    rng = np.random.default_rng(seed)
    t_wall = time.perf_counter()

    # the object in the human hand, in front of the robot; the robot looks at it
    rotations, prob = stable_poses(obj.mesh)
    rest = rotations[rng.choice(len(prob), p=prob)]
    yaw = Rotation.from_euler("z", rng.uniform(-np.pi, np.pi)).as_matrix()
    R_obj = yaw @ rest
    centre = np.array([0.0, 0.0, cfg.height])
    T_obj = np.eye(4)
    T_obj[:3, :3], T_obj[:3, 3] = R_obj, centre
    human = T_obj.copy()  # the human grip frame = the object's frame at the start
    bearing = rng.uniform(-0.5, 0.5)  # the robot's side: -x, give or take 30°
    elevation = rng.uniform(0.15, 0.45)  # looking a little down at the object
    toward = np.array([-math.cos(bearing), math.sin(bearing), 0.0])
    eye = centre + cfg.start_distance * np.array(
        [-math.cos(bearing) * math.cos(elevation), math.sin(bearing) * math.cos(elevation),
         math.sin(elevation)]
    )  # fmt: skip
    cam_to_wrist = wrist_camera()
    cam0 = look_at(eye, centre)
    wrist0 = cam0 @ np.linalg.inv(cam_to_wrist)
    camera = l515_camera()
    camera.pose = cam0
    scene = Scene([obj], [T_obj], make_table(), camera, seed)
    palm = _palm(obj, R_obj, -toward)
    world = SimWorld(scene, hand, xml=_handover_xml(scene, hand, human, palm))
    path, t_final = human_path(rng, human, toward)
    m, d = world.model, world.data
    human_mocap = int(m.body_mocapid[m.body("human").id])
    grip = m.equality("grip").id
    palm_geom = m.geom("human_palm").id
    world.set_wrist(wrist0)
    mujoco.mj_forward(m, d)

    result = HandoverResult(False, "timeout", obj.category, obj.name)

    def render(noise_rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """This instant's wrist-camera cloud (camera frame), the camera pose, and the points
        on the human hand (the mask a hand segmenter gives a real system)."""
        cam_pose = world.wrist_pose() @ cam_to_wrist
        camera.pose = cam_pose
        o = world.object_poses()[0]
        box = _box_mesh(d.geom_xpos[palm_geom], d.geom_xmat[palm_geom], m.geom_size[palm_geom])
        meshes = [obj.mesh.copy().apply_transform(o), box, scene.table]
        depth, ids = camera.render_depth(meshes, noise_rng)
        cloud, labels = depth_to_cloud(depth, camera.intrinsics, ids)
        return cloud, cam_pose, cloud[labels == 1]

    noise = np.random.default_rng([seed, 7])
    points, cam_pose, person = render(noise)
    perception = _Replan(tracker) if method == "replan" else tracker
    try:
        track = perception.start(points, camera_pose=cam_pose, avoid=person)
    except NoGraspToTrackError:
        result.reason = "no_grasp"
        return _finish(result, world, t_wall)
    # where the first grasp sits on the object: its pose relative to the object
    grasp_in_obj = np.linalg.inv(world.object_poses()[0]) @ track.pose
    result.info.update(_grasp_site(obj, world, palm_geom, track.pose[:3, 3]))
    world.set_fingers(track.grasp.q_preshape[0])
    mujoco.mj_forward(m, d)

    run = _Runner(world, replace(cfg.trial, control_dt=cfg.control_dt))
    t0 = world.sim_time()

    def now() -> float:
        return world.sim_time() - t0

    arm = SimServoArm(world)
    guard = ServoGuard(arm, cfg.limits, clock=now)
    ctl = HandoverController(guard, cfg.phases)
    latency = float(cfg.latency[method])
    period = max(cfg.frame_dt, latency)
    pending: list[tuple] = []  # (due, wrist, pre-grasp, lost, grasp point, captured)
    next_frame = 0.0
    # the first frame's answer is there at once (the human waits for the robot)
    wrist_T, pre_T = _wrists(track)
    ctl.on_track(wrist_T, pre_T, False, stamp=0.0, point=track.pose[:3, 3].copy(), captured=0.0)
    diag = _Diagnosis(world, palm_geom)
    try:
        while now() < cfg.max_time:
            t = now()
            d.mocap_pos[human_mocap] = path(t)[:3, 3]
            d.mocap_quat[human_mocap] = _quat(path(t)[:3, :3])
            if t >= next_frame:
                next_frame += period
                points, cam_pose, person = render(noise)
                if method == ORACLE:
                    track.pose = world.object_poses()[0] @ grasp_in_obj
                    lost, ms, similarity = False, 0.0, 1.0
                elif method == "replan":
                    track, lost, ms = perception.update(track, points, cam_pose, avoid=person)
                    similarity = 1.0
                elif len(points) < 10:  # the view is empty (too close, or looking away)
                    lost, ms, similarity = True, 0.0, 0.0
                    track.lost = True
                else:
                    up = perception.update(track, points, camera_pose=cam_pose)
                    lost, ms, similarity = up.lost, up.timing_ms["total"], up.similarity
                result.update_ms.append(ms)
                result.frames += 1
                result.lost_frames += int(lost)
                truth = world.object_poses()[0] @ grasp_in_obj
                if not lost:
                    result.errors.append(float(np.linalg.norm(track.pose[:3, 3] - truth[:3, 3])))
                    rel = track.pose[:3, :3].T @ truth[:3, :3]
                    c = np.clip((np.trace(rel) - 1) / 2, -1, 1)
                    result.angle_errors.append(float(np.arccos(c)))
                wrist_T, pre_T = _wrists(track)
                pending.append((t + latency, wrist_T, pre_T, lost, track.pose[:3, 3].copy(), t))
                if log is not None:
                    err = float(np.linalg.norm(track.pose[:3, 3] - truth[:3, 3]))
                    gap = np.linalg.norm(world.wrist_pose()[:3, 3] - pre_T[:3, 3])
                    tc = np.linalg.inv(cam_pose) @ truth[:, 3]
                    seen = int((np.linalg.norm(points - tc[:3], axis=1) < 0.03).sum())
                    log.append((round(t, 2), ctl.phase, bool(lost), round(similarity, 3),
                                round(err, 4), seen,
                                round(float(gap), 3), guard.reason))  # fmt: skip
            while pending and pending[0][0] <= t + 1e-9:
                _, wrist_T, pre_T, lost, point, captured = pending.pop(0)
                ctl.on_track(wrist_T, pre_T, lost, stamp=now(), point=point, captured=captured)
            if ctl.tick() == "close":
                break
            run.tick()
            diag.tick(ctl.phase, now())
        else:
            result.info["phase"] = ctl.phase
            result.info["guard"] = guard.reason
            truth_wrist = world.object_poses()[0] @ grasp_in_obj @ track.wrist_in_grasp
            result.info.update(diag.report(truth_wrist, track, ctl))
            return _finish(result, world, t_wall)
        result.info["closed_at"] = now()
        truth_wrist = world.object_poses()[0] @ grasp_in_obj @ track.wrist_in_grasp
        e_t, e_r = pose_error(world.wrist_pose(), truth_wrist)
        result.info["wrist_error_mm"] = round(1000 * e_t, 1)
        result.info["wrist_angle_error_deg"] = round(float(np.degrees(e_r)), 1)
        result.info.update(diag.report(truth_wrist, track, ctl))
        touching = _close_and_release(run, world, track, grip, cfg, path, human_mocap, now)
        result.info["palm_contact_closing"] = diag.palm_contact()
        result.info["touched_before_release"] = touching
        W = world.wrist_pose()
        touched = world.hand_contacts() & ~world.removed
        result.info["touched_after_close"] = bool(touched.any())
        _lift(run, W, cfg.trial)
        if not _held(world, cfg.trial).any():
            result.reason = "dropped" if touched.any() else "empty"
            return _finish(result, world, t_wall)
        shake = rng.normal(size=2)
        _hold(run, W, np.append(shake / np.linalg.norm(shake), 0.0), cfg.trial)
    except _Unstable:
        result.reason = "unstable"
        return _finish(result, world, t_wall)
    if _held(world, cfg.trial).any():
        result.success, result.reason = True, "ok"
    else:
        result.reason = "dropped"
    result.info["t_final_approach"] = t_final
    return _finish(result, world, t_wall)


class _Diagnosis:
    """Why a hand-over fails, measured on the simulator's truth (never fed to the controller):
    the object's speed over the last 0.3 s, and the ticks in which the robot hand touched the
    human palm or the object before closing."""

    def __init__(self, world: SimWorld, palm_geom: int):
        self.world, self.palm = world, palm_geom
        self.hist: list[tuple[float, np.ndarray]] = []
        self.palm_ticks = {"pregrasp": 0, "approach": 0}
        self.object_ticks = {"pregrasp": 0, "approach": 0}

    def palm_contact(self) -> bool:
        d, w = self.world.data, self.world
        g1, g2 = d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon]
        return bool(
            np.any((g1 == self.palm) & w.is_hand_geom[g2])
            or np.any((g2 == self.palm) & w.is_hand_geom[g1])
        )

    def tick(self, phase: str, t: float) -> None:
        self.hist.append((t, self.world.object_poses()[0][:3, 3].copy()))
        if len(self.hist) > 40:
            self.hist.pop(0)
        if phase in self.palm_ticks:
            self.palm_ticks[phase] += int(self.palm_contact())
            self.object_ticks[phase] += int(self.world.hand_contacts()[0])

    def report(self, truth_wrist: np.ndarray, track, ctl) -> dict[str, Any]:
        W = self.world.wrist_pose()
        pre = truth_wrist @ np.linalg.inv(track.wrist_in_grasp) @ track.pregrasp_in_grasp
        axis = truth_wrist[:3, 3] - pre[:3, 3]
        axis /= max(np.linalg.norm(axis), 1e-9)
        e = truth_wrist[:3, 3] - W[:3, 3]
        recent = [p for t, p in self.hist if t >= self.hist[-1][0] - 0.3] if self.hist else []
        span = 0.3 if len(recent) > 1 else 1.0
        speed = float(np.linalg.norm(recent[-1] - recent[0]) / span) if len(recent) > 1 else 0.0
        return {
            "short_along_approach_mm": round(1000 * float(e @ axis), 1),
            "lateral_mm": round(1000 * float(np.linalg.norm(e - (e @ axis) * axis)), 1),
            "object_speed_mm_s": round(1000 * speed, 1),
            "tracked_speed_mm_s": round(1000 * min(ctl.target_speed, 9.999), 1),
            "palm_ticks": dict(self.palm_ticks),
            "object_ticks_before_close": dict(self.object_ticks),
        }


def _grasp_site(obj: SimObject, world: SimWorld, palm_geom: int, point: np.ndarray) -> dict:
    """Where the first plan's grasp point is (diagnostic): its distance (mm) to the object's
    surface and to the human palm's."""
    import trimesh

    d = world.data
    o = world.object_poses()[0]
    local = np.linalg.inv(o) @ np.append(point, 1.0)
    on_obj = float(np.abs(trimesh.proximity.signed_distance(obj.mesh, local[None, :3]))[0])
    box = _box_mesh(
        d.geom_xpos[palm_geom], d.geom_xmat[palm_geom], world.model.geom_size[palm_geom]
    )
    on_palm = float(np.abs(trimesh.proximity.signed_distance(box, point[None]))[0])
    return {
        "grasp_to_object_mm": round(1000 * on_obj, 1),
        "grasp_to_palm_mm": round(1000 * on_palm, 1),
    }


def _wrists(track) -> tuple[np.ndarray, np.ndarray]:
    """(wrist, pre-grasp wrist) (4,4) world of a track's grasp now."""
    return track.pose @ track.wrist_in_grasp, track.pose @ track.pregrasp_in_grasp


def _close_and_release(run, world, track, grip: int, cfg, path, human_mocap: int, now) -> bool:
    """Close the fingers (all servo targets together, the slowest at its speed, as
    ``sim.trial``) while the human holds still, then the human lets go and withdraws.
    Returns whether the hand touched the object when the human let go."""
    j = world.act_joint
    u0 = np.asarray(track.grasp.q_preshape[0], np.float64)[j]
    u1 = np.asarray(track.grasp.q_grasp[0], np.float64)[j]
    speed = np.array([a.max_speed for a in world.hand.profile.actuators])
    T = float((np.abs(u1 - u0) / speed).max()) if len(u0) else 0.0
    d = world.data

    def human() -> None:  # the person goes on holding (its path: a tremor by now) meanwhile
        H = path(now())
        d.mocap_pos[human_mocap] = H[:3, 3]
        d.mocap_quat[human_mocap] = _quat(H[:3, :3])

    t = 0.0
    while t < T + cfg.trial.close_dwell:
        t += run.dt
        s = min(t / T, 1.0) if T > 0 else 1.0
        d.ctrl[world.finger_act] = u0 + s * (u1 - u0)
        human()
        run.tick()
    t = 0.0
    while t < cfg.release_delay:
        t += run.dt
        human()
        run.tick()
    held_at = path(now())
    touching = bool(world.hand_contacts()[0])
    d.eq_active[grip] = 0  # the human lets go, and takes the hand away (down, 10 cm)
    t = 0.0
    while t < 0.5:
        t += run.dt
        down = held_at.copy()
        down[2, 3] -= 0.1 * min(t / 0.5, 1.0)
        d.mocap_pos[human_mocap] = down[:3, 3]
        run.tick()
    return touching


def _box_mesh(pos, xmat, half):
    import trimesh

    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.asarray(xmat).reshape(3, 3), pos
    return trimesh.creation.box(extents=2 * np.asarray(half), transform=T)


def _finish(result: HandoverResult, world: SimWorld, t_wall: float) -> HandoverResult:
    result.sim_time = world.sim_time()
    result.wall_time = time.perf_counter() - t_wall
    return result


# ------------------------------------------------------------------------------ runs
def handover_objects(objects: str, trials: int, seed: int) -> list[SimObject]:
    """The trials' objects: builtin = the six procedural categories in turn (fresh shapes
    from ``seed``), else the folder's objects in turn."""
    if objects == "builtin":
        out = []
        for i in range(trials):
            rng = np.random.default_rng([seed, i, 11])
            out.append(make_object(rng, CATEGORIES[i % len(CATEGORIES)]))
        return out
    from .objects import load_objects

    pool = load_objects(objects)
    if not pool:
        raise ValueError(f"no usable objects under {objects}")
    return [pool[i % len(pool)] for i in range(trials)]


def summarize(results: list[HandoverResult]) -> dict[str, Any]:
    """The JSON summary: success rate, per category, reasons, tracking error, latency."""
    n = len(results)
    ok = sum(r.success for r in results)
    cats: dict[str, list[bool]] = {}
    reasons: dict[str, int] = {}
    for r in results:
        cats.setdefault(r.category, []).append(r.success)
        reasons[r.reason] = reasons.get(r.reason, 0) + 1
    err = np.array([e for r in results for e in r.errors])
    ang = np.array([e for r in results for e in r.angle_errors])
    ms = np.array([x for r in results for x in r.update_ms])
    frames = sum(r.frames for r in results)
    # the true wrist-to-grasp distance when the hand closed (the execution's accuracy)
    closed = [r.info["wrist_error_mm"] for r in results if "wrist_error_mm" in r.info]

    def stats(x: np.ndarray, scale: float) -> dict[str, float | None]:
        if len(x) == 0:
            return {"mean": None, "median": None, "p90": None, "max": None}
        return {
            "mean": round(float(x.mean()) * scale, 2),
            "median": round(float(np.median(x)) * scale, 2),
            "p90": round(float(np.percentile(x, 90)) * scale, 2),
            "max": round(float(x.max()) * scale, 2),
        }

    return {
        "trials": n,
        "successes": ok,
        "success_rate": round(ok / n, 4) if n else 0.0,
        "categories": {
            c: {
                "trials": len(v),
                "successes": int(sum(v)),
                "success_rate": round(sum(v) / len(v), 4),
            }
            for c, v in sorted(cats.items())
        },
        "reasons": dict(sorted(reasons.items())),
        "tracking_error_mm": stats(err, 1000.0),
        "tracking_angle_error_deg": stats(ang, 180.0 / math.pi),
        "lost_fraction": round(sum(r.lost_frames for r in results) / frames, 4) if frames else 0,
        "frames": frames,
        "update_ms": stats(ms, 1.0),
        "closed": len(closed),
        "wrist_error_at_close_mm": stats(np.array(closed) / 1000.0, 1000.0),
    }
