"""Human-to-robot hand-over on the executor side: a servo guard and the hand-over phases.

Safety lives here, between the tracker and the arm, not in the simulator: whatever the
tracker says, the arm gets only commands that respect

* a speed limit on the servo target (m/s and rad/s), lowered near the person (a linear ramp
  from ``max_speed`` at ``slow_distance`` to ``near_speed`` at ``near_distance`` and closer);
* a step limit per command, and a refusal of targets that jump (a tracker glitch or a switch
  to another object is not chased);
* a watchdog: no fresh target within ``watchdog_s`` stops the arm;
* a stop while the track is ``lost``;
* commands at the arm's own rate (``rate_hz``): ``ServoGuard.tick`` is called once per arm
  cycle and sends exactly one ``servo`` (or ``stop``) per call.

:class:`HandoverController` runs the phases: servo to the tracked pre-grasp pose; once aligned
there and the target is slow, servo along the approach to the tracked grasp pose; once aligned
there, ``close`` (the caller closes the hand; the person lets go when it has closed). During
the approach the grasp's orientation is held at its value when the approach began and only
the tracked grasp point's motion is followed (close up, the camera sees too little of the
object for its orientation). The
simulator's arm twin is driven through the same classes (``multigrasp.sim.handover``).

Frames: every pose is the wrist (flange) in the arm's base frame, (4,4) float64, metres.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.spatial.transform import Rotation


@runtime_checkable
class ServoArm(Protocol):
    """What the guard needs of an arm (``client.robots`` arms and the simulator's twin)."""

    def pose(self) -> np.ndarray:
        """(4,4) the wrist in the base frame now."""
        ...

    def servo(self, T: np.ndarray) -> None:
        """Stream one Cartesian set-point (4,4); the arm's controller tracks it."""
        ...

    def stop(self) -> None:
        """Stop moving (hold the current pose)."""
        ...


@dataclass(frozen=True)
class GuardLimits:
    """The servo guard's limits (m, m/s, rad/s, s, Hz).

    Attributes:
        rate_hz: the arm's servo rate; one command per ``tick``.
        max_speed: target speed far from the person.
        near_speed: target speed within ``near_distance`` of the person.
        near_distance, slow_distance: the slow-down ramp's ends (distance from wrist to person).
        max_angular_speed: target turn rate.
        max_step: the most one command moves (m), whatever the speed allows.
        max_target_jump: a new target this far (m) from the last one is refused: stop.
        watchdog_s: no fresh target for this long: stop.
    """

    rate_hz: float = 100.0
    max_speed: float = 0.25
    near_speed: float = 0.06
    near_distance: float = 0.12
    slow_distance: float = 0.35
    max_angular_speed: float = 1.2
    max_step: float = 0.01
    max_target_jump: float = 0.10
    watchdog_s: float = 0.5

    def __post_init__(self) -> None:
        if self.rate_hz <= 0 or self.max_speed <= 0 or self.near_speed <= 0:
            raise ValueError("rate and speeds must be positive")
        if self.near_speed > self.max_speed or self.near_distance > self.slow_distance:
            raise ValueError("need near_speed <= max_speed and near_distance <= slow_distance")

    def speed_at(self, distance: float) -> float:
        """The speed limit (m/s) with the wrist ``distance`` (m) from the person."""
        span = max(self.slow_distance - self.near_distance, 1e-9)
        s = float(np.clip((distance - self.near_distance) / span, 0.0, 1.0))
        return self.near_speed + s * (self.max_speed - self.near_speed)


class ServoGuard:
    """Bounded servo commands toward a target that the perception side updates.

    Args:
        arm: a :class:`ServoArm`.
        limits: :class:`GuardLimits`.
        clock: seconds (monotonic); the simulator passes its own.
    """

    def __init__(self, arm: ServoArm, limits: GuardLimits | None = None, clock=time.monotonic):
        self.arm = arm
        self.limits = limits or GuardLimits()
        self.clock = clock
        self.target: np.ndarray | None = None
        self.person: np.ndarray | None = None
        self.stamp = -np.inf
        self.lost = False
        self.reason = "no target"  # why the last tick stopped ("" when it moved)
        self._command: np.ndarray | None = None
        self._stopped = True

    def set_target(
        self, T: np.ndarray, *, person=None, lost: bool = False, stamp=None, switch: bool = False
    ) -> bool:
        """A fresh target (4,4) from the tracker; ``person`` (3,) the person's hand (default:
        the target's position: in a hand-over the object is in it); ``lost`` stops the arm;
        ``switch``: a deliberate change of target (pre-grasp to grasp), exempt from the jump
        check. Returns False when the target was refused (it jumped)."""
        T = np.asarray(T, np.float64)
        now = self.clock() if stamp is None else float(stamp)
        if (
            not lost
            and not switch
            and self.target is not None
            and not self.lost
            and np.linalg.norm(T[:3, 3] - self.target[:3, 3]) > self.limits.max_target_jump
        ):
            self.lost, self.reason = True, "target jumped"
            return False
        self.target, self.stamp, self.lost = T, now, bool(lost)
        self.person = T[:3, 3].copy() if person is None else np.asarray(person, np.float64)
        return True

    def tick(self) -> np.ndarray | None:
        """One arm cycle: send the next bounded command toward the target and return it, or
        stop the arm and return None (no target, lost, stale, jumped)."""
        lim = self.limits
        now = self.clock()
        if self.target is None:
            return self._stop("no target")
        if self.lost:
            return self._stop("lost" if self.reason != "target jumped" else self.reason)
        if now - self.stamp > lim.watchdog_s:
            return self._stop("watchdog")
        current = np.asarray(self.arm.pose(), np.float64)
        if self._command is None or self._stopped:
            self._command = current  # restart from where the arm is, never from a stale command
        C = self._command
        dt = 1.0 / lim.rate_hz
        person = current[:3, 3] + lim.slow_distance if self.person is None else self.person
        v = lim.speed_at(float(np.linalg.norm(current[:3, 3] - person)))
        delta = self.target[:3, 3] - C[:3, 3]
        dist = float(np.linalg.norm(delta))
        turn = Rotation.from_matrix(self.target[:3, :3] @ C[:3, :3].T).as_rotvec()
        angle = float(np.linalg.norm(turn))
        # one fraction of the way for position and orientation alike: the wrist moves along
        # the straight path between the poses, so an eye-in-hand camera that sees the target
        # at both ends keeps it in view in between
        step = min(v * dt, lim.max_step)
        f = min(1.0, step / max(dist, 1e-12), lim.max_angular_speed * dt / max(angle, 1e-12))
        out = np.eye(4)
        out[:3, 3] = C[:3, 3] + f * delta
        out[:3, :3] = Rotation.from_rotvec(f * turn).as_matrix() @ C[:3, :3]
        self._command, self._stopped, self.reason = out, False, ""
        self.arm.servo(out)
        return out

    def _stop(self, reason: str) -> None:
        if not self._stopped:
            self.arm.stop()
        self._stopped, self.reason = True, reason
        return None


def pose_error(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    """(distance m, angle rad) between poses (4,4)."""
    d = float(np.linalg.norm(A[:3, 3] - B[:3, 3]))
    c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1.0) / 2.0
    return d, float(np.arccos(np.clip(c, -1.0, 1.0)))


@dataclass(frozen=True)
class HandoverConfig:
    """When the phases change (m, rad, m/s, s)."""

    align_distance: float = 0.012
    align_angle: float = 0.12
    pregrasp_dwell_s: float = 0.25  # aligned at the pre-grasp this long before the approach
    max_target_speed: float = 0.08  # the approach starts only while the target moves slower
    close_distance: float = 0.01
    close_angle: float = 0.12


class HandoverController:
    """The hand-over phases over a :class:`ServoGuard`: ``"pregrasp"`` → ``"approach"`` →
    ``"close"``. Feed it each tracked frame (``on_track``) and call ``tick`` at the arm rate;
    when ``tick`` returns ``"close"`` the caller closes the hand (the guard holds the arm)."""

    def __init__(self, guard: ServoGuard, config: HandoverConfig | None = None):
        self.guard = guard
        self.config = config or HandoverConfig()
        self.phase = "pregrasp"
        self.grasp: np.ndarray | None = None
        self.pregrasp: np.ndarray | None = None
        self.target_speed = np.inf
        self._aligned_since: float | None = None
        self._last: tuple[float, np.ndarray] | None = None
        self._frozen: tuple[np.ndarray, np.ndarray] | None = None
        self._point: np.ndarray | None = None

    def on_track(
        self, wrist: np.ndarray, pregrasp: np.ndarray, lost: bool, stamp=None, point=None
    ) -> None:
        """The tracked grasp's wrist pose and pre-grasp wrist pose (4,4, base frame) of one
        frame, whether the track is lost, and the tracked grasp point (3,) (default: the
        wrist's position)."""
        now = self.guard.clock() if stamp is None else float(stamp)
        wrist = np.asarray(wrist, np.float64)
        if self._last is not None and not lost and now > self._last[0]:
            step = np.linalg.norm(wrist[:3, 3] - self._last[1][:3, 3])
            self.target_speed = float(step / (now - self._last[0]))
        if not lost:
            self._last = (now, wrist)
        point = wrist[:3, 3] if point is None else np.asarray(point, np.float64)
        if self.phase == "approach" and self._frozen is not None and not lost:
            # at close range the camera sees a sliver of the object and its orientation
            # estimate degrades: keep the pose the approach began with and follow only the
            # grasp point's motion since
            base, at = self._frozen
            wrist = base.copy()
            wrist[:3, 3] += point - at
        self._point = point
        self.grasp, self.pregrasp = wrist, np.asarray(pregrasp, np.float64)
        target = self.pregrasp if self.phase == "pregrasp" else self.grasp
        if self.phase != "close":
            self.guard.set_target(target, person=wrist[:3, 3], lost=lost, stamp=now)

    def tick(self) -> str:
        """One arm cycle; returns the phase."""
        cfg = self.config
        if self.phase == "close" or self.grasp is None:
            if self.phase == "close":
                self.guard._stop("closing")
            return self.phase
        self.guard.tick()
        pose = np.asarray(self.guard.arm.pose(), np.float64)
        now = self.guard.clock()
        if self.phase == "pregrasp":
            d, a = pose_error(pose, self.pregrasp)
            ok = d < cfg.align_distance and a < cfg.align_angle and not self.guard.lost
            if not ok:
                self._aligned_since = None
            elif self._aligned_since is None:
                self._aligned_since = now
            elif (
                now - self._aligned_since >= cfg.pregrasp_dwell_s
                and self.target_speed < cfg.max_target_speed
            ):
                self.phase = "approach"
                self._frozen = (self.grasp.copy(), self._point.copy())
                self.guard.set_target(
                    self.grasp, person=self.grasp[:3, 3], stamp=self.guard.stamp, switch=True
                )
        elif self.phase == "approach":
            d, a = pose_error(pose, self.grasp)
            if d < cfg.close_distance and a < cfg.close_angle and not self.guard.lost:
                self.phase = "close"
                self.guard._stop("closing")
        return self.phase


__all__ = [
    "GuardLimits",
    "HandoverConfig",
    "HandoverController",
    "ServoArm",
    "ServoGuard",
    "pose_error",
]
