"""Flexiv Rizon 4 over flexivrdk **2.x** (pinned ``flexivrdk==2.1.0``, the registry's current).

RDK 2 addresses the arm through joint groups (``robot.groups()``, ``robot.states()`` is a
{group: RobotStates} map, ``SendCartesianMotionForce`` takes {group: NrtCartesianCmd}); RDK 1.x
(``Robot(sn)`` + ``states().tcp_pose`` on one arm, ``SendCartesianMotionForce(pose, ...)``) is
not supported. flexivrdk ships wheels for CPython 3.10, 3.12 and 3.14 only — none for 3.11 — so
the ``robots`` extra installs it with a ``python_version != "3.11"`` marker.

Motion: NRT Cartesian motion-force mode with every axis in motion control; poses are
``[x, y, z, qw, qx, qy, qz]`` in the robot's world frame. The cell file's flange → hand
transform becomes the active tool's TCP (``Tool.Add`` / ``Tool.Switch``) with the hand's mass,
so ``states.tcp_pose`` is the hand's wrist frame and it is never applied twice. A target
outside the workspace box raises before anything is sent; each motion is polled for a fault,
a released-then-pressed e-stop and its timeout, and ``Stop()`` ends it.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .base import ArmBase, Workspace, from_quat_pose, to_quat_pose
from .errors import ConnectionError, MotionTimeoutError, SafetyStopError, require

__all__ = ["FLEXIVRDK_VERSION", "FlexivArm"]

FLEXIVRDK_VERSION = "2.1.0"
TOOL_NAME = "multigrasp_hand"
_HINT = (
    f"flexivrdk {FLEXIVRDK_VERSION} has wheels for CPython 3.10, 3.12 and 3.14, none for 3.11: "
    "run the cell from a 3.10 or 3.12 virtualenv"
)


class FlexivArm(ArmBase):
    """A Flexiv Rizon arm by serial number (e.g. ``"Rizon4-123456"``).

    Args:
        serial_number: the robot's serial number (no spaces).
        workspace: the TCP box in the robot's world frame (m).
        tcp: (4, 4) flange → TCP (hand wrist frame) registered as the active tool.
        payload: (mass kg, centre of mass (3,) m in the flange frame) of that tool.
        speed_scale: 0..1 scaling of every commanded velocity and acceleration.
        max_angular_vel, max_angular_acc: rad/s, rad/s² caps of the NRT commands.
        position_tolerance, angle_tolerance: m, rad: when a move counts as arrived.
        enable_timeout: s to wait for ``operational()`` after ``Enable()``.
    """

    def __init__(
        self,
        serial_number: str,
        workspace: Any = ((-0.8, -0.8, -0.1), (0.8, 0.8, 1.0)),
        tcp: np.ndarray | None = None,
        *,
        payload: tuple[float, Any] | None = None,
        speed_scale: float = 1.0,
        max_angular_vel: float = 1.0,
        max_angular_acc: float = 5.0,
        position_tolerance: float = 0.002,
        angle_tolerance: float = 0.01,
        enable_timeout: float = 30.0,
        poll_s: float = 0.01,
        servo_rate: float = 100.0,
    ):
        self._rdk = rdk = require("flexivrdk", f"flexivrdk=={FLEXIVRDK_VERSION}", hint=_HINT)
        self.serial_number, self.workspace = serial_number, Workspace.of(workspace)
        self.speed_scale = float(np.clip(speed_scale, 0.01, 1.0))
        self.max_angular_vel, self.max_angular_acc = max_angular_vel, max_angular_acc
        self.position_tolerance, self.angle_tolerance = position_tolerance, angle_tolerance
        self.poll_s, self.servo_period = float(poll_s), 1.0 / float(servo_rate)
        try:
            self._robot = robot = rdk.Robot(serial_number)
        except Exception as exc:
            raise ConnectionError(
                f"Flexiv {serial_number}: {exc}. Check the Ethernet cable, that this PC is on "
                "the robot's subnet, the serial number, and that Remote mode is enabled in "
                "Flexiv Elements"
            ) from exc
        if robot.fault() and not robot.ClearFault():
            raise SafetyStopError(
                f"Flexiv {serial_number}: a fault cannot be cleared; see Elements' event log"
            )
        self.check_estop()
        robot.Enable()
        t0 = time.monotonic()
        while not robot.operational():
            if time.monotonic() - t0 > enable_timeout:
                raise SafetyStopError(
                    f"Flexiv {serial_number}: not operational {enable_timeout} s after Enable(); "
                    "release the e-stop and the enabling switch, check Remote mode"
                )
            time.sleep(0.1)
        self._group = robot.groups()[0]
        if tcp is not None:
            self._set_tool(tcp, payload)
        robot.SwitchMode(rdk.Mode.NRT_CARTESIAN_MOTION_FORCE)
        robot.SetForceControlAxis(self._group, [False] * 6)  # pure motion control

    def _set_tool(self, tcp: np.ndarray, payload: tuple[float, Any] | None) -> None:
        rdk, robot = self._rdk, self._robot
        robot.SwitchMode(rdk.Mode.IDLE)  # tools change in IDLE only
        tool = rdk.Tool(robot)
        params = rdk.ToolParams()
        if payload is not None:
            params.mass = float(payload[0])
            params.CoM = [float(c) for c in payload[1]]
        params.tcp_location = to_quat_pose(tcp)
        if tool.exist(TOOL_NAME):
            tool.Switch("Flange")
            tool.Remove(TOOL_NAME)
        tool.Add(TOOL_NAME, params)
        tool.Switch(TOOL_NAME)

    def _states(self):
        return self._robot.states()[self._group]

    def check_estop(self) -> None:
        if not self._robot.estop_released():
            raise SafetyStopError(
                f"Flexiv {self.serial_number}: emergency stop pressed; release it, then re-run"
            )

    def check_safety(self) -> None:
        self.check_estop()
        if self._robot.fault():
            raise SafetyStopError(
                f"Flexiv {self.serial_number}: fault (collision, limit or torque); clear it "
                "in Elements or with ClearFault() after checking the cell"
            )

    def state(self) -> dict:
        r = self._robot
        return {
            "operational": bool(r.operational()),
            "fault": bool(r.fault()),
            "estop_released": bool(r.estop_released()),
            "busy": bool(r.busy()),
            "tcp_pose": list(self._states().tcp_pose),
        }

    # -- the Arm interface
    def pose(self) -> np.ndarray:
        return from_quat_pose(self._states().tcp_pose)

    def flange_pose(self) -> np.ndarray:
        return from_quat_pose(self._states().flange_pose)

    def _send(self, T: np.ndarray, speed: float, acceleration: float) -> None:
        s = self.speed_scale
        cmd = self._rdk.NrtCartesianCmd(
            to_quat_pose(T), [0.0] * 6, [0.0] * 6, float(speed) * s,
            self.max_angular_vel * s, float(acceleration) * s, self.max_angular_acc * s,
        )  # fmt: skip
        self._robot.SendCartesianMotionForce({self._group: cmd})

    def _arrived(self, T: np.ndarray) -> bool:
        P = self.pose()
        dp = float(np.linalg.norm(P[:3, 3] - T[:3, 3]))
        c = (np.trace(P[:3, :3].T @ T[:3, :3]) - 1.0) / 2.0
        return dp < self.position_tolerance and np.arccos(np.clip(c, -1, 1)) < self.angle_tolerance

    def move_linear(
        self, T: np.ndarray, speed: float, acceleration: float, *, timeout: float | None = None
    ) -> None:
        T = self.check_target(T)
        self.check_safety()
        dist = float(np.linalg.norm(T[:3, 3] - self.pose()[:3, 3]))
        limit = timeout if timeout is not None else self.motion_timeout(
            dist, speed * self.speed_scale, acceleration * self.speed_scale
        )  # fmt: skip
        self._send(T, speed, acceleration)
        t0 = time.monotonic()
        while not self._arrived(T):
            try:
                self.check_safety()
            except SafetyStopError:
                self._robot.Stop()
                raise
            if time.monotonic() - t0 > limit:
                self._robot.Stop()
                raise MotionTimeoutError(
                    f"Flexiv {self.serial_number}: target not reached after {limit:.1f} s "
                    "(stopped); check for contact or an obstacle and the target's reachability"
                )
            time.sleep(self.poll_s)

    def servo(self, T: np.ndarray) -> None:
        T = self.check_target(T)
        t0 = time.monotonic()
        self._send(T, 0.5, 2.0)
        rest = self.servo_period - (time.monotonic() - t0)
        if rest > 0:
            time.sleep(rest)

    def stop(self) -> None:
        self._robot.Stop()

    def close(self) -> None:
        try:
            self._robot.Stop()
        except Exception:  # already disconnected: nothing to stop
            pass
