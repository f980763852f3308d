"""The simulated cell: ``SimArm``, ``SimHand``, ``SimCamera`` over the MuJoCo world (docs/design.md
§10–§11).

They implement the interfaces of ``multigrasp.client.robots.base`` so ``GraspExecutor`` runs
unchanged against the simulator (``multigrasp cell run --config sim``):

* ``SimArm``: the floating, force-limited wrist of ``sim.physics`` driven like a UR5 — linear
  moves follow a half-cosine profile capped by the commanded speed and acceleration (and the
  cell's ``sim.max_speed``), in the arm's base frame (``sim.base_in_world``), with the cell's
  flange → hand transform as its TCP; a target beyond the UR5's reach from its shoulder raises
  ``UnreachableError``, one outside the workspace ``WorkspaceError``, both before anything
  moves. When contact holds the wrist more than ``protective_lag`` behind its target the arm
  goes into a protective stop (``SafetyStopError``), as a real UR does. ``inject_estop(after_s)``
  presses the emergency stop that many simulated seconds into the next motion.
* ``SimHand``: the hand's torque-limited finger servos in Inspire device units: targets ramp at
  the commanded speeds, FORCE_SET scales each actuator's torque limit, and STATUS is derived
  from the servo state (moving, reached, stopped by force), as the real hand reports it.
* ``SimCamera``: the depth camera at the cell's camera → base transform (``mount: stand``) or
  riding on the flange (``mount: wrist``, ``transforms.camera_to_flange``), rendered with the
  simulator's D415-like noise (``sim.camera``), points in the camera's optical frame.

The clock is the simulator's: ``SimCell.sleep(dt)`` steps the physics, so the executor's timeouts
and polling run in simulated seconds. Metres, radians, seconds.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from multigrasp.client.robots.base import (
    HAND_DOF,
    STATUS_FORCE_STOP,
    STATUS_GRASPING,
    STATUS_REACHED,
    STATUS_RELEASING,
    STATUS_STALLED,
    Frame,
    Workspace,
    actuator_vector,
)
from multigrasp.client.robots.cell import Cell, CellConfig
from multigrasp.client.robots.errors import (
    MotionTimeoutError,
    RobotError,
    SafetyStopError,
    UnreachableError,
)
from multigrasp.hands.hand import get_hand

from .camera import SIM_STREAM, DepthCamera
from .mjcf import _quat
from .physics import SimWorld
from .scenes import Scene
from .trial import _angle, _nlerp, _smooth

__all__ = ["SimArm", "SimCamera", "SimCell", "SimHand"]

CONTROL_DT = 0.01  # s: the controller's update period (100 Hz)
UR5_SHOULDER = 0.089159  # m: the shoulder axis above the base (UR5 d1)


class SimUnstable(RobotError):
    """The physics blew up (the world was recovered); the attempt is void."""


class SimCell:
    """One simulated cell: the world of the current plate plus its three devices."""

    def __init__(self, config: CellConfig, hand_profile: str | None = None):
        if not config.simulated:
            raise ValueError("SimCell needs a cell file with arm.kind: sim")
        self.config = config
        self.hand_model = get_hand(hand_profile or config.hand.profile)
        self.base_in_world = config.sim.base_in_world.matrix4()
        self.world: SimWorld | None = None
        self.arm = SimArm(self)
        self.hand = SimHand(self)
        self.camera = SimCamera(self)
        self.rng = np.random.default_rng(0)

    # -- the world
    def load(self, scene: Scene, seed: int = 0) -> None:
        """Build ``scene``'s world, settle it with the arm at home and the hand open."""
        self.world = SimWorld(scene, self.hand_model)
        self.world.settle()  # (hand parked far away while the objects come to rest)
        self.rng = np.random.default_rng(seed)
        self.hand.reset()
        self.arm.reset(self.config.arm.home.matrix4())
        self.settle()

    def settle(self, max_time: float = 2.0, speed: float = 0.005) -> None:
        """Step (devices holding still) until the objects rest or ``max_time`` s passed."""
        t = 0.0
        while t < max_time:
            self.tick()
            t += CONTROL_DT
            live = ~self.world.removed
            if not live.any() or self.world.object_speeds()[live].max() < speed:
                break

    @property
    def n_steps(self) -> int:
        return max(1, int(round(CONTROL_DT / self.world.timestep)))

    def tick(self) -> None:
        """One control period: hand servos ramp, physics steps, health is checked."""
        if self.world is None:
            raise RobotError("the simulated cell has no scene loaded")
        self.hand._update(CONTROL_DT)
        self.world.step(self.n_steps)
        if not self.world.healthy():
            self.world.recover()
            self.arm.reset(self.config.arm.home.matrix4())
            raise SimUnstable("simulation unstable: the world was reset to its last rest state")

    def sleep(self, dt: float) -> None:
        for _ in range(max(1, int(math.ceil(float(dt) / CONTROL_DT - 1e-9)))):
            self.tick()

    def clock(self) -> float:
        return 0.0 if self.world is None else float(self.world.data.time)

    def world_pose(self, T_base: np.ndarray) -> np.ndarray:
        return self.base_in_world @ np.asarray(T_base, np.float64)

    def remove_fallen(self, fell_z: float = -0.02) -> list[int]:
        """Remove objects below the table top (dropped in the bin or knocked off)."""
        w = self.world
        fallen = np.flatnonzero(~w.removed & (w.lowest_points() < fell_z))
        for i in fallen:
            w.remove(int(i))
        return [int(i) for i in fallen]

    def held_object(self, held_height: float = 0.05, near: float = 0.15) -> int:
        """Index of the object in the hand (above the table, touching or between the fingers),
        -1 if none (the simulator's ground truth, which a real cell does not have)."""
        w = self.world
        high = w.lowest_points() > held_height
        wrist = w.wrist_pose()[:3, 3]
        com = np.array([w.data.xpos[b] for b in w.object_bodies]).reshape(-1, 3)
        close = np.linalg.norm(com - wrist, axis=1) < near
        ok = high & (w.hand_contacts() | close) & ~w.removed
        return int(np.flatnonzero(ok)[0]) if ok.any() else -1

    def as_cell(self) -> Cell:
        return Cell(self.config, self.arm, self.hand, self.camera, self.sleep, self.clock,
                    {"sim": self})  # fmt: skip


class SimArm:
    """The simulated UR5-like arm (see the module docstring)."""

    def __init__(self, cell: SimCell, protective_lag: float = 0.03, protective_angle: float = 0.3):
        self.cell = cell
        cfg = cell.config
        self.workspace: Workspace = Workspace.of((cfg.arm.workspace.min, cfg.arm.workspace.max))
        self.tcp = cfg.flange_to_hand()
        self.reach = cfg.sim.reach
        self.max_speed = cfg.sim.max_speed * cfg.arm.speed_scale
        self.protective_lag, self.protective_angle = protective_lag, protective_angle
        self.estopped = False
        self.protective_stopped = False
        self._estop_at: float | None = None
        self.commands: list[tuple[str, np.ndarray]] = []  # every motion accepted (for tests)

    # -- state
    def reset(self, home: np.ndarray) -> None:
        """Put the TCP at ``home`` (base frame) at rest; clears the stops."""
        self.estopped = self.protective_stopped = False
        self._estop_at = None
        self.cell.world.set_wrist(self.cell.world_pose(home))
        mujoco.mj_forward(self.cell.world.model, self.cell.world.data)

    def inject_estop(self, after_s: float) -> None:
        """Press the e-stop ``after_s`` simulated seconds into the next motion."""
        self._estop_at = float(after_s)

    def release_estop(self) -> None:
        self.estopped = False

    def clear_protective_stop(self) -> None:
        self.protective_stopped = False

    def state(self) -> dict:
        return {
            "emergency_stopped": self.estopped,
            "protective_stopped": self.protective_stopped,
            "tcp_pose": np.round(self.pose(), 5).tolist(),
        }

    def pose(self) -> np.ndarray:
        return np.linalg.inv(self.cell.base_in_world) @ self.cell.world.wrist_pose()

    def flange_pose(self) -> np.ndarray:
        return self.pose() @ np.linalg.inv(self.tcp)

    def check_safety(self) -> None:
        if self.estopped:
            raise SafetyStopError("simulated arm: emergency stop pressed; release it")
        if self.protective_stopped:
            raise SafetyStopError("simulated arm: protective stop (contact); clear it")

    def check_reach(self, T: np.ndarray) -> None:
        flange = np.asarray(T, np.float64) @ np.linalg.inv(self.tcp)
        r = float(np.linalg.norm(flange[:3, 3] - np.array([0.0, 0.0, UR5_SHOULDER])))
        if r > self.reach:
            raise UnreachableError(
                f"simulated UR5: the flange at {np.round(flange[:3, 3], 3).tolist()} m is "
                f"{r:.3f} m from the shoulder, beyond its {self.reach} m reach"
            )

    def _check(self, T: np.ndarray, what: str) -> np.ndarray:
        T = self.workspace.check(T, what)
        self.check_reach(T)
        self.check_safety()
        return T

    # -- motion
    def _target(self, Tw: np.ndarray) -> None:
        d, k = self.cell.world.data, self.cell.world.target_mocap
        d.mocap_pos[k] = Tw[:3, 3]
        d.mocap_quat[k] = _quat(Tw[:3, :3])

    def _watch(self, Tw_target: np.ndarray, t_motion: float) -> None:
        """After a tick: the e-stop injection and the protective stop on lag."""
        if self._estop_at is not None and t_motion >= self._estop_at:
            self._estop_at = None
            self.estopped = True
        if self.estopped:
            self.stop()
            raise SafetyStopError("simulated arm: emergency stop pressed mid-motion (stopped)")
        W = self.cell.world.wrist_pose()
        lag = float(np.linalg.norm(W[:3, 3] - Tw_target[:3, 3]))
        if (
            lag > self.protective_lag
            or _angle(W[:3, :3], Tw_target[:3, :3]) > self.protective_angle
        ):
            self.protective_stopped = True
            self.stop()
            raise SafetyStopError(
                f"simulated arm: protective stop, the TCP is held {lag * 1000:.0f} mm behind its "
                "target (contact)"
            )

    def move_linear(
        self, T: np.ndarray, speed: float, acceleration: float, *, timeout: float | None = None,
        tolerance: float = 0.005,
    ) -> None:  # fmt: skip
        T = self._check(T, "move_linear target")
        self.commands.append(("move_linear", T.copy()))
        cell = self.cell
        P = cell.world.wrist_pose()
        Tw = cell.world_pose(T)
        dist = float(np.linalg.norm(Tw[:3, 3] - P[:3, 3]))
        ang = _angle(P[:3, :3], Tw[:3, :3])
        v = min(float(speed), self.max_speed)
        a = max(float(acceleration), 1e-3)
        # half-cosine: peak speed pi/2 d/T, peak acceleration pi^2/2 d/T^2; 1 rad/s on turns
        dur = max(0.5 * math.pi * dist / v, math.pi * math.sqrt(dist / (2 * a)),
                  0.5 * math.pi * ang / 1.0, CONTROL_DT)  # fmt: skip
        limit = timeout if timeout is not None else 2.0 * dur + 2.0
        q0, q1 = _quat(P[:3, :3]), _quat(Tw[:3, :3])
        t = 0.0
        while t < dur:
            t += CONTROL_DT
            s = _smooth(t / dur)
            Tt = np.eye(4)
            Tt[:3, 3] = P[:3, 3] + s * (Tw[:3, 3] - P[:3, 3])
            qt = _nlerp(q0, q1, s)
            Tt[:3, :3] = _mat(qt)
            self._target(Tt)
            cell.tick()
            self._watch(Tt, t)
            if t > limit:
                self.stop()
                raise MotionTimeoutError(f"simulated arm: move not done after {limit:.1f} s")
        while True:  # the servo settles on the final target
            W = cell.world.wrist_pose()
            if (
                np.linalg.norm(W[:3, 3] - Tw[:3, 3]) < tolerance
                and _angle(W[:3, :3], Tw[:3, :3]) < 0.05
            ):
                return
            t += CONTROL_DT
            cell.tick()
            self._watch(Tw, t)
            if t > limit:
                self.stop()
                raise MotionTimeoutError(
                    f"simulated arm: target not reached after {limit:.1f} s (stopped)"
                )

    def servo(self, T: np.ndarray) -> None:
        T = self._check(T, "servo target")
        Tw = self.cell.world_pose(T)
        self._target(Tw)
        self.cell.tick()
        self._watch(Tw, 0.0)

    def stop(self) -> None:
        """Hold the TCP where it is now."""
        if self.cell.world is not None:
            self._target(self.cell.world.wrist_pose())

    def close(self) -> None:
        self.stop()

    def __enter__(self) -> SimArm:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _mat(q: np.ndarray) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, np.float64))
    return R.reshape(3, 3)


class SimHand:
    """The simulated Inspire hand in device units (see the module docstring)."""

    def __init__(self, cell: SimCell, reached_units: int = 20):
        self.cell = cell
        self.hand = cell.hand_model
        if len(self.hand.actuator_names) != len(HAND_DOF):
            raise ValueError("SimHand speaks the Inspire's 6 actuators")
        self.max_speed = np.array([a.max_speed for a in self.hand.profile.actuators])  # rad/s
        self.reached_units = reached_units
        self.reset()

    def reset(self) -> None:
        self.target = np.full(6, 1000.0)
        self.speed = np.full(6, 1000.0)
        self.force = np.full(6, 1000.0)
        self._ctrl: np.ndarray | None = None
        self._limits: np.ndarray | None = None
        w = self.cell.world
        if w is not None:
            self._limits = w.model.actuator_forcerange[w.finger_act, 1].copy()
            self._ctrl = self._units_to_ctrl(np.full(6, 1000.0))
            w.set_fingers(w.hand.chain.open)

    def _units_to_ctrl(self, u: np.ndarray) -> np.ndarray:
        q = self.hand.actuators_to_joints(np.asarray(u, np.float64)[None])[0]
        return q[self.cell.world.act_joint]

    def _update(self, dt: float) -> None:
        """Ramp each servo target toward its goal at its commanded speed."""
        w = self.cell.world
        if self._ctrl is None:
            return
        goal = self._units_to_ctrl(self.target)
        step = self.max_speed * (self.speed / 1000.0) * dt
        self._ctrl = self._ctrl + np.clip(goal - self._ctrl, -step, step)
        w.data.ctrl[w.finger_act] = self._ctrl

    def _units(self, values: Any) -> np.ndarray:
        v = np.asarray(values, np.float64).reshape(-1)
        if v.shape != (6,) or np.any((v < -1) | (v > 1000)):
            raise ValueError("the hand takes 6 values 0..1000 (-1 = unchanged)")
        return v

    def set_actuators(self, values: Any) -> None:
        v = self._units(values)
        self.target = np.where(v < 0, self.target, v)

    def set_speeds(self, values: Any) -> None:
        v = self._units(values)
        self.speed = np.where(v < 0, self.speed, np.maximum(v, 1.0))

    def set_forces(self, values: Any) -> None:
        v = self._units(values)
        self.force = np.where(v < 0, self.force, v)
        w = self.cell.world
        lim = self._limits * np.maximum(self.force, 1.0) / 1000.0
        w.model.actuator_forcerange[w.finger_act, 0] = -lim
        w.model.actuator_forcerange[w.finger_act, 1] = lim

    def set_posture(self, posture: Any) -> None:
        self.set_actuators(actuator_vector(posture))

    def actuators(self) -> np.ndarray:
        w = self.cell.world
        q = w.data.qpos[w.hand_qpos]
        return np.rint(self.hand.joints_to_actuators(q[None])[0]).astype(int)

    def forces(self) -> np.ndarray:
        w = self.cell.world
        f = np.abs(w.data.actuator_force[w.finger_act]) / self._limits * 1000.0
        return np.rint(f).astype(int)

    def status(self) -> np.ndarray:
        w = self.cell.world
        goal = self._units_to_ctrl(self.target)
        ramping = np.abs(goal - self._ctrl) > 1e-6
        qd = np.abs(w.data.qvel[w.hand_dof][w.act_joint])
        moving = ramping | (qd > 0.05)
        err = self.actuators() - self.target  # > 0: short of a closing target (units fall)
        forced = self.forces() >= 0.8 * self.force
        out = np.where(np.abs(err) <= self.reached_units, STATUS_REACHED,
                       np.where(forced, STATUS_FORCE_STOP, STATUS_STALLED))  # fmt: skip
        closing = self.target < self.actuators()  # units fall as a finger closes
        out = np.where(moving, np.where(closing, STATUS_GRASPING, STATUS_RELEASING), out)
        return out.astype(int)

    def errors(self) -> np.ndarray:
        return np.zeros(6, int)

    def state(self) -> dict:
        return {"actuators": self.actuators().tolist(), "forces": self.forces().tolist(),
                "status": self.status().tolist(), "errors": self.errors().tolist()}  # fmt: skip

    def close(self) -> None:
        pass


class SimCamera:
    """The cell's camera: fixed (stand) or where the arm's flange puts it (wrist)."""

    def __init__(self, cell: SimCell):
        self.cell = cell
        self.last_labels: np.ndarray | None = None  # object index per point (ground truth)
        self.last_points: np.ndarray | None = None

    def capture(self) -> Frame:
        cell = self.cell
        w = cell.world
        live = np.flatnonzero(~w.removed)
        poses = w.object_poses()
        s = w.scene
        cam_world = cell.world_pose(cell.config.camera_pose_now(cell.arm))
        cam = DepthCamera(pose=cam_world, **SIM_STREAM)
        scene = Scene([s.objects[i] for i in live], [poses[i] for i in live], s.table, cam, s.seed)
        cloud = scene.render(np.random.default_rng(cell.rng.integers(2**32)))
        lab = cloud.labels
        self.last_labels = np.where(lab >= 0, live[np.maximum(lab, 0)], -1)
        self.last_points = cloud.points
        return Frame(points=cloud.points.astype(np.float32), depth_intrinsics=cloud.intrinsics,
                     timestamp=cell.clock())  # fmt: skip

    def state(self) -> dict:
        return {"stream": [SIM_STREAM["width"], SIM_STREAM["height"]], "kind": "sim"}

    def close(self) -> None:
        pass
