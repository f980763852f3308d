"""Universal Robots UR5 / UR5e over ur_rtde (RTDE control + receive interfaces).

Poses: ur_rtde speaks ``[x, y, z, rx, ry, rz]`` (m, rotation vector) in the controller's
**base** frame — which is the URDF ``base_link`` turned half a turn about z (``kinematics``
keeps that straight). The cell file's flange → hand transform is set as the controller's TCP
(``setTcp``) once at connection, so ``pose()`` and every target are the hand's wrist frame.

Motions: ``moveL`` runs asynchronously and is polled (``getAsyncOperationProgress``), so a
timeout, a protective stop or an e-stop mid-motion is seen within one poll (10 ms) and the arm is
stopped (``stopL``). The controller watchdog (``setWatchdog``) is kicked by a daemon thread: if
this process dies or hangs the RTDE script halts the arm. A target outside the workspace box
raises ``WorkspaceError`` before any command is sent.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import ArmBase, Workspace, from_rotvec_pose, to_rotvec_pose
from .errors import (
    ConnectionError,
    MotionTimeoutError,
    RobotError,
    SafetyStopError,
    require,
)

__all__ = ["ServoParams", "UR5Arm"]

# RTDE safety modes (ur_rtde getSafetyMode): 1 normal, 2 reduced, 3 protective stop,
# 4 recovery, 5 safeguard stop, 6 system e-stop, 7 robot e-stop, 8 violation, 9 fault
SAFETY_MODES = {
    1: "normal", 2: "reduced", 3: "protective stop", 4: "recovery", 5: "safeguard stop",
    6: "system emergency stop", 7: "robot emergency stop", 8: "violation", 9: "fault",
    10: "validate joint id", 11: "undefined", 12: "automatic mode safeguard stop",
    13: "system three-position enabling stop",
}  # fmt: skip
ROBOT_MODES = {
    -1: "no controller", 0: "disconnected", 1: "confirm safety", 2: "booting", 3: "power off",
    4: "power on", 5: "idle", 6: "backdrive", 7: "running", 8: "updating firmware",
}  # fmt: skip


class _Locked:
    """One RTDE interface shared by the caller and the watchdog thread: calls are serialised."""

    def __init__(self, obj: Any, lock: threading.RLock):
        self._obj, self._lock = obj, lock

    def __getattr__(self, name: str):
        fn = getattr(self._obj, name)

        def call(*args):
            with self._lock:
                return fn(*args)

        return call


@dataclass(frozen=True)
class ServoParams:
    """servoL parameters (ur_rtde): ``speed``/``acceleration`` (unused by current firmware but
    passed), ``time`` = the loop period (s), ``lookahead`` (0.03..0.2 s), ``gain`` (100..2000)."""

    speed: float = 0.5
    acceleration: float = 0.5
    time: float = 0.008  # 125 Hz
    lookahead: float = 0.1
    gain: float = 300.0


class UR5Arm(ArmBase):
    """A UR5 / UR5e at ``host``.

    Args:
        host: the controller's IP (the teach pendant's Settings → Network).
        workspace: the TCP box in the base frame, ``((x0, y0, z0), (x1, y1, z1))`` m.
        tcp: (4, 4) flange → TCP (the hand's wrist frame); None keeps the controller's TCP.
        servo: servoL parameters (the cell file's ``arm.servo``).
        payload: (mass kg, centre of gravity (3,) m from the flange) set with ``setPayload``.
        speed_scale: 0..1, the speed slider (``RTDEIOInterface.setSpeedSlider``).
        watchdog_hz: minimum RTDE input rate before the controller stops (0: no watchdog).
        poll_s: polling period of asynchronous motions (s).
    """

    def __init__(
        self,
        host: str,
        workspace: Any = ((-0.8, -0.8, -0.1), (0.8, 0.8, 0.9)),
        tcp: np.ndarray | None = None,
        *,
        servo: ServoParams | None = None,
        payload: tuple[float, Any] | None = None,
        speed_scale: float | None = None,
        watchdog_hz: float = 10.0,
        poll_s: float = 0.01,
    ):
        hint = "on a UR5 with the External Control URCap or Remote Control mode"
        rtde_control = require("rtde_control", "ur_rtde", hint=hint)
        rtde_receive = require("rtde_receive", "ur_rtde", hint=hint)
        self.host, self.workspace = host, Workspace.of(workspace)
        self.servo_params = servo or ServoParams()
        self.poll_s = float(poll_s)
        self._servoing = False
        self._alive = True
        try:
            self._recv = rtde_receive.RTDEReceiveInterface(host)
            self._ctrl = _Locked(rtde_control.RTDEControlInterface(host), threading.RLock())
        except RuntimeError as exc:
            raise ConnectionError(
                f"UR at {host}: {exc}. Check the Ethernet cable and IP, that the robot is powered "
                "on with brakes released, and that it is in Remote Control mode (or the External "
                "Control program is running)"
            ) from exc
        self._io = None
        if speed_scale is not None:
            rtde_io = require("rtde_io", "ur_rtde")
            self._io = rtde_io.RTDEIOInterface(host)
            self._io.setSpeedSlider(float(np.clip(speed_scale, 0.0, 1.0)))
        if tcp is not None:
            self._ok(self._ctrl.setTcp(to_rotvec_pose(tcp)), "setTcp")
        if payload is not None:
            mass, cog = payload
            self._ok(self._ctrl.setPayload(float(mass), [float(c) for c in cog]), "setPayload")
        self._watchdog = None
        if watchdog_hz > 0:
            self._ok(self._ctrl.setWatchdog(float(watchdog_hz)), "setWatchdog")
            self._watchdog = threading.Thread(
                target=self._kick, args=(0.5 / watchdog_hz,), daemon=True
            )
            self._watchdog.start()

    # -- helpers
    def _kick(self, period: float) -> None:
        while self._alive:
            try:
                self._ctrl.kickWatchdog()
            except Exception:  # the connection is gone: the controller stops by itself
                return
            time.sleep(period)

    def _ok(self, result: Any, what: str) -> None:
        if result is False:
            raise RobotError(
                f"UR at {self.host}: {what} was refused; {self._state_text()}. Check that the "
                "robot is in Remote Control mode and no popup waits on the pendant"
            )

    def _state_text(self) -> str:
        s = self.state()
        return f"safety mode {s['safety_mode']}, robot mode {s['robot_mode']}"

    def check_safety(self) -> None:
        """Raise SafetyStopError if the arm is in a protective or emergency stop."""
        if self._recv.isEmergencyStopped():
            raise SafetyStopError(
                f"UR at {self.host}: emergency stop. Release the e-stop, then power on and "
                "release the brakes on the pendant"
            )
        if self._recv.isProtectiveStopped():
            raise SafetyStopError(
                f"UR at {self.host}: protective stop (collision or limit). Clear the area, "
                "unlock the protective stop on the pendant, then retry"
            )

    def state(self) -> dict:
        """Safety and robot mode, stops, speed scaling (``multigrasp cell check``)."""
        sm, rm = int(self._recv.getSafetyMode()), int(self._recv.getRobotMode())
        return {
            "safety_mode": SAFETY_MODES.get(sm, str(sm)),
            "robot_mode": ROBOT_MODES.get(rm, str(rm)),
            "protective_stopped": bool(self._recv.isProtectiveStopped()),
            "emergency_stopped": bool(self._recv.isEmergencyStopped()),
            "speed_scaling": float(self._recv.getSpeedScaling()),
            "tcp_pose": list(self._recv.getActualTCPPose()),
        }

    # -- the Arm interface
    def pose(self) -> np.ndarray:
        return from_rotvec_pose(self._recv.getActualTCPPose())

    def flange_pose(self) -> np.ndarray:
        return from_rotvec_pose(self._ctrl.getActualToolFlangePose())

    def move_linear(
        self, T: np.ndarray, speed: float, acceleration: float, *, timeout: float | None = None
    ) -> None:
        T = self.check_target(T)
        self.check_safety()
        self._end_servo()
        start = self.pose()
        dist = float(np.linalg.norm(T[:3, 3] - start[:3, 3]))
        limit = timeout if timeout is not None else self.motion_timeout(dist, speed, acceleration)
        self._ok(self._ctrl.moveL(to_rotvec_pose(T), float(speed), float(acceleration), True),
                 "moveL")  # fmt: skip
        t0 = time.monotonic()
        while True:
            try:
                self.check_safety()
            except SafetyStopError:
                self._ctrl.stopL(10.0)
                raise
            if self._ctrl.getAsyncOperationProgress() < 0:  # < 0: no async motion running
                break
            if time.monotonic() - t0 > limit:
                self._ctrl.stopL(max(float(acceleration), 1.0))
                raise MotionTimeoutError(
                    f"UR at {self.host}: moveL not done after {limit:.1f} s (stopped); check "
                    "for an obstacle, the speed slider and the target's reachability"
                )
            time.sleep(self.poll_s)
        self.check_safety()
        off = float(np.linalg.norm(self.pose()[:3, 3] - T[:3, 3]))
        if off > 0.005:  # the controller dropped or cut the move short without a stop
            raise RobotError(
                f"UR at {self.host}: moveL ended {off * 1000:.0f} mm from its target; "
                f"{self._state_text()}"
            )

    def servo(self, T: np.ndarray) -> None:
        T = self.check_target(T)
        p = self.servo_params
        t0 = self._ctrl.initPeriod()
        self._servoing = True
        self._ok(
            self._ctrl.servoL(to_rotvec_pose(T), p.speed, p.acceleration, p.time, p.lookahead,
                              p.gain), "servoL")  # fmt: skip
        self._ctrl.waitPeriod(t0)

    def _end_servo(self) -> None:
        if self._servoing:
            self._ctrl.servoStop(2.0)
            self._servoing = False

    def stop(self) -> None:
        if self._servoing:
            self._end_servo()
        else:
            self._ctrl.stopL(2.0)

    def close(self) -> None:
        self._alive = False
        try:
            self._ctrl.stopScript()
        finally:
            self._ctrl.disconnect()
            self._recv.disconnect()
            if self._io is not None:
                self._io.disconnect()
