"""One simulated grasp trial (docs/design.md §11): pre-grasp → approach → close → lift → hold →
verdict.

The wrist starts at the pre-grasp pose with the hand in its pre-shape (the arm's free-space
motion is not simulated), then every motion is a force-limited servo following a target that
moves with bounded speed and acceleration (a half-cosine profile), updated at ``control_dt``
like a real arm controller:

1. approach: the target slides from the pre-grasp to the grasp pose; if the wrist is then not
   within ``blocked_tolerance`` of it (contact held it back) the trial ends as ``"blocked"``;
2. close: the finger servo targets ramp together from ``q_preshape`` to ``q_grasp``, the
   slowest actuator at its ``max_speed``, so all contacts arrive at once; ``q_grasp`` lies past
   contact, so the torque-limited fingers stop on the object and squeeze with at most
   ``max_force`` each;
3. lift the wrist ``lift_height`` (0.2 m) straight up (world +z);
4. hold ``hold_time`` (1 s) while shaking ±``shake_amplitude`` (2 cm) at ``shake_frequency``
   (2 Hz) along a horizontal direction drawn from ``rng``.

Success iff an object ends more than ``held_height`` (5 cm) above the table and touches the hand
(or lies within ``near_distance`` of the wrist, i.e. between the fingers). Deterministic: the same
world state and rng state give the same result.

Frames: the grasp's poses come in the camera frame and ``camera_pose`` (4, 4) maps camera →
world; metres, radians, seconds.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from multigrasp.hands.hand import Hand

from .mjcf import _quat
from .physics import SimWorld

__all__ = ["TrialConfig", "TrialGrasp", "TrialResult", "run_trial"]


@dataclass(frozen=True)
class TrialGrasp:
    """One grasp to execute, poses in the **camera** frame.

    Attributes:
        wrist: (4, 4) wrist pose at the grasp.
        pregrasp: (4, 4) wrist pose at the start of the approach.
        q_preshape: (J,) rad, hand posture during the approach.
        q_grasp: (J,) rad, closing target (past contact).
    """

    wrist: np.ndarray
    pregrasp: np.ndarray
    q_preshape: np.ndarray
    q_grasp: np.ndarray

    @classmethod
    def from_rows(cls, grasps: Any, k: int = 0) -> TrialGrasp:
        """Row k of any array-backed grasp collection with fields ``wrist`` (K, 4, 4),
        ``pregrasp`` (K, 4, 4), ``q_preshape`` (K, J), ``q_grasp`` (K, J) (the planner's
        ``GraspArray``), or a single grasp with unbatched fields."""
        f = [np.asarray(getattr(grasps, n), np.float64) for n in _FIELDS]
        if f[0].ndim == 3:
            f = [x[k] for x in f]
        return cls(*f)


_FIELDS = ("wrist", "pregrasp", "q_preshape", "q_grasp")


@dataclass(frozen=True)
class TrialConfig:
    """Trial timing and thresholds (m, m/s, s, Hz)."""

    approach_speed: float = 0.25  # peak speed of the approach (m/s)
    settle_time: float = 0.1  # dwell after the approach before the blocked check (s)
    blocked_tolerance: float = 0.01  # m: wrist farther than this from the grasp pose = blocked
    blocked_angle: float = 0.15  # rad: same for orientation
    start_penetration: float = 0.005  # m: deeper contact at the pre-grasp aborts the trial
    close_dwell: float = 0.25  # s after the slowest finger reached its target
    lift_height: float = 0.2
    lift_time: float = 0.7  # s (peak speed ≈ 0.45 m/s, peak acceleration ≈ 2 m/s²)
    hold_time: float = 1.0
    shake_amplitude: float = 0.02
    shake_frequency: float = 2.0
    shake_ramp: float = 0.2  # s: the shake fades in and out
    held_height: float = 0.05  # m above the table
    near_distance: float = 0.15  # m from the wrist origin: "between the fingers"
    control_dt: float = 0.01  # s: target update period (100 Hz)


@dataclass
class TrialResult:
    """Outcome of one trial.

    Attributes:
        success: an object is in the hand after the hold.
        object_index: index of the held object (scene order), -1 if none.
        reason: ``"ok"``, ``"blocked"`` (the approach did not reach the grasp pose),
            ``"start_collision"`` (the hand penetrates something at the pre-grasp), ``"empty"``
            (closed on nothing), ``"dropped"`` (touched an object but did not keep it),
            ``"unstable"`` (the physics blew up; the world was recovered).
        sim_time: simulated seconds; wall_time: wall-clock seconds.
        info: diagnostics (wrist error at the grasp (m), touched objects, ...).
    """

    success: bool
    object_index: int
    reason: str
    sim_time: float
    wall_time: float
    info: dict[str, Any] = field(default_factory=dict)


class _Unstable(Exception):
    pass


def _smooth(tau: float) -> float:
    """Half-cosine motion profile on [0, 1]: zero speed at both ends."""
    tau = min(max(tau, 0.0), 1.0)
    return 0.5 - 0.5 * math.cos(math.pi * tau)


def _nlerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """Normalised quaternion interpolation (w, x, y, z), shortest way."""
    if float(q0 @ q1) < 0.0:
        q1 = -q1
    q = (1.0 - s) * q0 + s * q1
    return q / np.linalg.norm(q)


def _angle(R0: np.ndarray, R1: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(R0.T @ R1) - 1.0) / 2.0, -1.0, 1.0)))


class _Runner:
    """Steps the world at the control rate, with a health check per tick."""

    def __init__(self, world: SimWorld, cfg: TrialConfig):
        self.w = world
        self.n = max(1, int(round(cfg.control_dt / world.timestep)))
        self.dt = self.n * world.timestep
        self.max_penetration = 0.0  # m, deepest hand-world contact seen at a tick

    def tick(self) -> None:
        self.w.step(self.n)
        if not self.w.healthy():
            raise _Unstable
        self.max_penetration = max(self.max_penetration, self.w.hand_world_penetration())

    def target(self, pos: np.ndarray, quat: np.ndarray | None = None) -> None:
        d, k = self.w.data, self.w.target_mocap
        d.mocap_pos[k] = pos
        if quat is not None:
            d.mocap_quat[k] = quat


def _held(world: SimWorld, cfg: TrialConfig) -> np.ndarray:
    """(N,) bool: above the table by held_height and touching or between the fingers."""
    high = world.lowest_points() > cfg.held_height
    wrist = world.wrist_pose()[:3, 3]
    com = np.array([world.data.xpos[b] for b in world.object_bodies]).reshape(-1, 3)
    near = np.linalg.norm(com - wrist, axis=1) < cfg.near_distance
    return high & (world.hand_contacts() | near) & ~world.removed


def run_trial(
    world: SimWorld,
    grasp: TrialGrasp | Any,
    camera_pose: np.ndarray,
    hand: Hand,
    rng: np.random.Generator,
    config: TrialConfig | None = None,
    reset: bool = True,
) -> TrialResult:
    """Execute one grasp in ``world`` and judge it.

    Args:
        world: the scene; with ``reset`` the trial starts from its last settled state
            (``settle`` / ``remove``), so trials on one settled scene are independent.
        grasp: a ``TrialGrasp`` or anything ``TrialGrasp.from_rows`` takes (first row), poses in
            the camera frame.
        camera_pose: (4, 4) camera → world.
        hand: the hand the world was built with (joint order of the postures).
        rng: draws the shake direction.
        config: timings and thresholds (default ``TrialConfig()``).

    Returns:
        A ``TrialResult``. The world is left as the trial ended (hand at the lifted pose);
        after a success call ``world.remove(result.object_index)``, then ``world.settle()``.
    """
    if hand is not world.hand and hand.joint_names != world.hand.joint_names:
        raise ValueError("run_trial: hand differs from the world's hand")
    cfg = config or TrialConfig()
    g = grasp if isinstance(grasp, TrialGrasp) else TrialGrasp.from_rows(grasp)
    cam = np.asarray(camera_pose, np.float64)
    W = cam @ np.asarray(g.wrist, np.float64)
    P = cam @ np.asarray(g.pregrasp, np.float64)
    q_pre = np.asarray(g.q_preshape, np.float64).reshape(-1)
    q_grasp = np.asarray(g.q_grasp, np.float64).reshape(-1)
    shake_dir = rng.normal(size=2)
    shake_dir = np.append(shake_dir / max(np.linalg.norm(shake_dir), 1e-12), 0.0)

    t_wall = time.perf_counter()
    if reset:
        world.recover()
    t_sim = world.sim_time()
    info: dict[str, Any] = {}

    run = _Runner(world, cfg)

    def done(success: bool, idx: int, reason: str) -> TrialResult:
        info["max_penetration"] = run.max_penetration
        return TrialResult(
            success, idx, reason, world.sim_time() - t_sim, time.perf_counter() - t_wall, info
        )

    world.set_fingers(q_pre)
    world.set_wrist(P)
    mujoco.mj_forward(world.model, world.data)
    pen = world.hand_world_penetration()
    info["start_penetration"] = pen
    if pen > cfg.start_penetration:
        return done(False, -1, "start_collision")
    try:
        _approach(run, P, W, cfg, info)
        err = float(np.linalg.norm(world.wrist_pose()[:3, 3] - W[:3, 3]))
        ang = _angle(world.wrist_pose()[:3, :3], W[:3, :3])
        info["wrist_error"], info["wrist_angle_error"] = err, ang
        if err > cfg.blocked_tolerance or ang > cfg.blocked_angle:
            return done(False, -1, "blocked")
        _close(run, world, q_pre, q_grasp, cfg)
        touched = world.hand_contacts() & ~world.removed
        info["touched"] = np.flatnonzero(touched).tolist()
        _lift(run, W, cfg)
        if not _held(world, cfg).any():
            info["lost_in"] = "lift"
            return done(False, -1, "dropped" if touched.any() else "empty")
        _hold(run, W, shake_dir, cfg)
    except _Unstable:
        world.recover()
        return done(False, -1, "unstable")
    held = _held(world, cfg)
    if not held.any():
        info["lost_in"] = "hold"
        return done(False, -1, "dropped")
    low = np.where(held, world.lowest_points(), -np.inf)
    return done(True, int(np.argmax(low)), "ok")


def _approach(run: _Runner, P: np.ndarray, W: np.ndarray, cfg: TrialConfig, info: dict) -> None:
    dist = float(np.linalg.norm(W[:3, 3] - P[:3, 3]))
    # half-cosine: peak speed = pi/2 * dist / T
    T = max(0.5 * math.pi * dist / cfg.approach_speed, 0.1)
    q0, q1 = _quat(P[:3, :3]), _quat(W[:3, :3])
    t = 0.0
    while t < T + cfg.settle_time:
        t += run.dt
        s = _smooth(t / T)
        run.target(P[:3, 3] + s * (W[:3, 3] - P[:3, 3]), _nlerp(q0, q1, s))
        run.tick()
    info["approach_time"] = T


def _close(
    run: _Runner, world: SimWorld, q_pre: np.ndarray, q_grasp: np.ndarray, cfg: TrialConfig
) -> None:
    j = world.act_joint
    u0, u1 = q_pre[j], q_grasp[j]
    speed = np.array([a.max_speed for a in world.hand.profile.actuators])
    span = np.abs(u1 - u0)
    T = float((span / speed).max()) if len(span) else 0.0
    d = world.data
    t = 0.0
    while t < T + cfg.close_dwell:
        t += run.dt
        # All servo targets arrive together, the slowest actuator at its speed limit: fingers
        # that raced ahead would push a light object away before the thumb meets it.
        s = min(t / T, 1.0) if T > 0 else 1.0
        d.ctrl[world.finger_act] = u0 + s * (u1 - u0)
        run.tick()


def _lift(run: _Runner, W: np.ndarray, cfg: TrialConfig) -> None:
    t = 0.0
    up = np.array([0.0, 0.0, cfg.lift_height])
    while t < cfg.lift_time:
        t += run.dt
        run.target(W[:3, 3] + _smooth(t / cfg.lift_time) * up)
        run.tick()


def _hold(run: _Runner, W: np.ndarray, direction: np.ndarray, cfg: TrialConfig) -> None:
    top = W[:3, 3] + np.array([0.0, 0.0, cfg.lift_height])
    t, T, r = 0.0, cfg.hold_time, max(cfg.shake_ramp, 1e-6)
    while t < T:
        t += run.dt
        env = _smooth(min(t, T - t) / r)  # fades in and out: no jerk at either end
        off = cfg.shake_amplitude * env * math.sin(2.0 * math.pi * cfg.shake_frequency * t)
        run.target(top + off * direction)
        run.tick()
