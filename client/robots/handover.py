"""Human-to-robot hand-over on the executor side: a servo guard and the hand-over phases.

Safety lives here, between the tracker and the arm, not in the simulator: whatever the
tracker says, the arm gets only commands that respect

* a speed limit on the servo target (m/s and rad/s), lowered near the person (a linear ramp
  from ``max_speed`` at ``slow_distance`` to ``near_speed`` at ``near_distance`` and closer;
  the turn rate alike, ``max_angular_speed`` to ``near_angular_speed``);
* a step limit per command in position and in rotation, and a refusal of targets that jump
  (a tracker glitch or a switch to another object is not chased), predictions between frames
  included;
* a watchdog: no fresh target within ``watchdog_s`` stops the arm;
* a stop while the track is ``lost``;
* commands at the arm's own rate (``rate_hz``): ``ServoGuard.tick`` is called once per arm
  cycle and sends exactly one ``servo`` (or ``stop``) per call.

:class:`HandoverController` runs the phases: servo to the tracked pre-grasp pose; once aligned
there and the target is slow, servo along the approach to the tracked grasp pose; once aligned
there for a while and the target is still, ``close`` (the caller closes the hand; the person
lets go when it has closed). The whole 6-D pose is followed, predicted from each frame's
capture time over the latency with the target's windowed motion (:class:`TargetMotion`);
``HandoverConfig(follow="point")`` holds the orientation from the approach on instead. The
simulator's arm twin is driven through the same classes (``multigrasp.sim.handover``).

Frames: every pose is the wrist (flange) in the arm's base frame, (4,4) float64, metres.
"""

from __future__ import annotations

import time
from collections import deque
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
        max_angular_speed: target turn rate far from the person; near_angular_speed: within
            ``near_distance`` (the same ramp as the speed).
        max_turn_step: the most one command turns (rad), whatever the turn rate allows.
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
    near_angular_speed: float = 0.8
    max_turn_step: float = 0.02
    max_step: float = 0.01
    max_target_jump: float = 0.10
    watchdog_s: float = 0.5

    def __post_init__(self) -> None:
        if self.rate_hz <= 0 or self.max_speed <= 0 or self.near_speed <= 0:
            raise ValueError("rate and speeds must be positive")
        if self.max_angular_speed <= 0 or self.near_angular_speed <= 0 or self.max_turn_step <= 0:
            raise ValueError("turn rates and the turn step must be positive")
        if self.near_speed > self.max_speed or self.near_distance > self.slow_distance:
            raise ValueError("need near_speed <= max_speed and near_distance <= slow_distance")
        if self.near_angular_speed > self.max_angular_speed:
            raise ValueError("need near_angular_speed <= max_angular_speed")

    def speed_at(self, distance: float) -> float:
        """The speed limit (m/s) with the wrist ``distance`` (m) from the person."""
        span = max(self.slow_distance - self.near_distance, 1e-9)
        s = float(np.clip((distance - self.near_distance) / span, 0.0, 1.0))
        return self.near_speed + s * (self.max_speed - self.near_speed)

    def turn_rate_at(self, distance: float) -> float:
        """The turn-rate limit (rad/s) with the wrist ``distance`` (m) from the person."""
        span = max(self.slow_distance - self.near_distance, 1e-9)
        s = float(np.clip((distance - self.near_distance) / span, 0.0, 1.0))
        return self.near_angular_speed + s * (self.max_angular_speed - self.near_angular_speed)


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
        self._frame_target: np.ndarray | None = None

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
        self._frame_target = T
        if lost:
            self.reason = "lost"  # a jump before is no longer why the arm stands
        self.person = T[:3, 3].copy() if person is None else np.asarray(person, np.float64)
        return True

    def predict(self, T: np.ndarray, *, person=None) -> bool:
        """Between frames: move the servo target to a prediction (4,4) of where the last
        frame's target is now. It keeps that frame's stamp (the watchdog still counts from the
        last fresh frame) and its lost or jumped state; a prediction farther than
        ``max_target_jump`` from that frame's target is refused and stops the arm. Returns
        False when it was ignored or refused."""
        if self.target is None or self.lost or self._frame_target is None:
            return False
        T = np.asarray(T, np.float64)
        if np.linalg.norm(T[:3, 3] - self._frame_target[:3, 3]) > self.limits.max_target_jump:
            self.lost, self.reason = True, "target jumped"
            return False
        self.target = T
        if person is not None:
            self.person = np.asarray(person, np.float64)
        return True

    def hold(self, reason: str) -> None:
        """Stop the arm on purpose (e.g. while the hand closes): one ``stop``, then none."""
        self._stop(reason)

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
        gap = float(np.linalg.norm(current[:3, 3] - person))
        v, w = lim.speed_at(gap), lim.turn_rate_at(gap)
        delta = self.target[:3, 3] - C[:3, 3]
        dist = float(np.linalg.norm(delta))
        turn = Rotation.from_matrix(self.target[:3, :3] @ C[:3, :3].T).as_rotvec()
        angle = float(np.linalg.norm(turn))
        # one fraction of the way for position and orientation alike: the wrist moves along
        # the straight path between the poses, so an eye-in-hand camera that sees the target
        # at both ends keeps it in view in between
        step = min(v * dt, lim.max_step)
        turn_step = min(w * dt, lim.max_turn_step)
        f = min(1.0, step / max(dist, 1e-12), turn_step / max(angle, 1e-12))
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


class TargetMotion:
    """The tracked target's motion over a short window of stamped frames, and its prediction.

    Each frame gives the grasp frame's pose (4,4, base frame) at the time its image was taken.
    The velocity (m/s) is the least-squares slope of the grasp point over the last
    ``window_s``; the spin (rad/s, base frame) is the rotation between the window's first and
    last frames over their time apart. A window, not the last pair of frames: one noisy frame
    (a tracker's jitter of a few millimetres at 10 Hz is 3-5 cm/s) neither fakes a motion that
    holds the hand back nor hides one that makes it close on a moving object.

    Args:
        window_s: the window (s).
        max_horizon_s: the prediction is extrapolated at most this far past the last frame
            (s): beyond it a constant velocity is a guess, and a stale track must not carry the
            arm along on its own.
    """

    def __init__(self, window_s: float = 0.3, max_horizon_s: float = 0.3):
        self.window_s = float(window_s)
        self.max_horizon_s = float(max_horizon_s)
        self._frames: deque[tuple[float, np.ndarray]] = deque()

    def add(self, stamp: float, pose: np.ndarray) -> None:
        """A frame: its capture time (s) and the grasp frame (4,4)."""
        if self._frames and stamp <= self._frames[-1][0]:
            self._frames.clear()  # time went back (a restart): start the window again
        self._frames.append((float(stamp), np.asarray(pose, np.float64).copy()))
        while len(self._frames) > 2 and stamp - self._frames[0][0] > self.window_s:
            self._frames.popleft()

    def reset(self) -> None:
        self._frames.clear()

    @property
    def last(self) -> tuple[float, np.ndarray] | None:
        return self._frames[-1] if self._frames else None

    def velocity(self) -> np.ndarray:
        """(3,) m/s of the grasp point over the window (zeros with fewer than two frames)."""
        if len(self._frames) < 2:
            return np.zeros(3)
        t = np.array([f[0] for f in self._frames])
        p = np.array([f[1][:3, 3] for f in self._frames])
        t = t - t.mean()
        return (t @ (p - p.mean(axis=0))) / max(float(t @ t), 1e-12)

    def spin(self) -> np.ndarray:
        """(3,) rad/s rotation vector rate in the base frame over the window."""
        if len(self._frames) < 2:
            return np.zeros(3)
        (t0, A), (t1, B) = self._frames[0], self._frames[-1]
        turn = Rotation.from_matrix(B[:3, :3] @ A[:3, :3].T).as_rotvec()
        return turn / max(t1 - t0, 1e-9)

    def speed(self) -> float:
        """The grasp point's speed (m/s) over the window; inf with fewer than two frames."""
        return float(np.linalg.norm(self.velocity())) if len(self._frames) >= 2 else np.inf

    def motion(self, now: float) -> np.ndarray:
        """(4,4) the predicted rigid motion (base frame) from the last frame to ``now`` (s):
        the grasp point moves by velocity · dt and the object turns about it by spin · dt."""
        M = np.eye(4)
        if len(self._frames) < 2:
            return M
        t_last, G = self._frames[-1]
        dt = float(np.clip(now - t_last, 0.0, self.max_horizon_s))
        R = Rotation.from_rotvec(self.spin() * dt).as_matrix()
        c = G[:3, 3]
        M[:3, :3] = R
        M[:3, 3] = c + self.velocity() * dt - R @ c
        return M


@dataclass(frozen=True)
class HandoverConfig:
    """When the phases change, and how the target is followed (m, rad, m/s, s).

    Attributes:
        align_distance, align_angle: aligned at the pre-grasp.
        pregrasp_dwell_s: aligned at the pre-grasp this long before the approach starts.
        max_target_speed: the approach starts only while the target (windowed) is slower.
        close_distance, close_angle: the wrist is this near the grasp pose to close. Tight: the
            servo converges onto the target, so the first instant inside a loose tolerance
            is the approach still that far short of the grasp depth.
        close_dwell_s: ... for this long without a break (several servo cycles and at least
            one fresh frame: one lucky tick is not alignment).
        close_target_speed: and the target (windowed) moves slower than this: the fingers
            take about half a second to close, and what moves meanwhile escapes them.
        speed_window_s: the target speed's window (``TargetMotion``).
        lead_s: the target is predicted this far ahead of now (the servo's lag behind its
            set-point); the perception latency is covered by predicting from each frame's
            capture time.
        max_horizon_s: the prediction's longest extrapolation past the last frame.
        max_frame_shift, max_frame_turn: a frame whose grasp frame is farther (m, rad) from
            the prediction for its capture time is an outlier and not taken (a person's hand
            moves an object by about 2.5 cm and 0.3 rad in a 0.1 s frame at most);
            relock_frames: that many outliers in a row are taken as the target after all, the
            motion estimate restarts, and an approach goes back to the pre-grasp.
        smoothing: the alpha filter's gain on each frame (1: the frames as they are).
        follow: ``"pose"``: the whole tracked pose (rotation too) through pre-grasp and
            approach; ``"point"``: from the approach on, the orientation the approach began
            with and only the grasp point's motion (for a tracker whose orientation is
            unreliable close up).
    """

    align_distance: float = 0.012
    align_angle: float = 0.12
    pregrasp_dwell_s: float = 0.25
    max_target_speed: float = 0.08
    close_distance: float = 0.005
    close_angle: float = 0.08
    close_dwell_s: float = 0.15
    close_target_speed: float = 0.03
    speed_window_s: float = 0.3
    lead_s: float = 0.05
    max_horizon_s: float = 0.3
    max_frame_shift: float = 0.03
    max_frame_turn: float = 0.5
    relock_frames: int = 5
    smoothing: float = 0.5
    follow: str = "pose"

    def __post_init__(self) -> None:
        if not 0.0 < self.smoothing <= 1.0:
            raise ValueError("smoothing must be in (0, 1]")
        if self.follow not in ("pose", "point"):
            raise ValueError("follow must be 'pose' or 'point'")


class HandoverController:
    """The hand-over phases over a :class:`ServoGuard`: ``"pregrasp"`` → ``"approach"`` →
    ``"close"``. Feed it each tracked frame (``on_track``) and call ``tick`` at the arm rate;
    when ``tick`` returns ``"close"`` the caller closes the hand (the guard holds the arm).

    Every tick the target is the last tracked pose moved by the predicted motion of the
    object (``TargetMotion``) from that frame's capture time to now + ``lead_s``: the arm
    servoes onto where the grasp is, not where it was a latency ago, and the set-point moves
    smoothly at the arm's rate instead of jumping at the camera's.
    """

    def __init__(self, guard: ServoGuard, config: HandoverConfig | None = None):
        self.guard = guard
        self.config = config or HandoverConfig()
        self.phase = "pregrasp"
        self.motion = TargetMotion(self.config.speed_window_s, self.config.max_horizon_s)
        self.grasp: np.ndarray | None = None  # this tick's (predicted) wrist target
        self.pregrasp: np.ndarray | None = None
        self._frame: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # wrist, pre, G
        self._stamp = -np.inf  # when the last frame arrived (the guard's watchdog)
        self._lost = True
        self._aligned_since: float | None = None
        self._frozen: tuple[np.ndarray, np.ndarray] | None = None  # follow="point"
        self.close_info: dict[str, float] = {}
        self.rejected = 0  # implausible frames in a row

    @property
    def target_speed(self) -> float:
        """The tracked grasp point's windowed speed (m/s)."""
        return self.motion.speed()

    def on_track(
        self,
        wrist: np.ndarray,
        pregrasp: np.ndarray,
        lost: bool,
        stamp=None,
        point=None,
        captured=None,
    ) -> None:
        """One tracked frame: the grasp's wrist pose and pre-grasp wrist pose (4,4, base
        frame), whether the track is lost, when it arrived (``stamp``, s; default now), the
        tracked grasp point (3,) (default: the wrist's position) and when its image was
        taken (``captured``, s; default ``stamp``)."""
        now = self.guard.clock() if stamp is None else float(stamp)
        captured = now if captured is None else float(captured)
        wrist = np.asarray(wrist, np.float64)
        pregrasp = np.asarray(pregrasp, np.float64)
        G = wrist.copy()
        G[:3, 3] = wrist[:3, 3] if point is None else np.asarray(point, np.float64)
        if lost:
            self._stamp, self._lost = now, True
            self.guard.set_target(self.guard.target if self.guard.target is not None else wrist,
                                  lost=True, stamp=now)  # fmt: skip
            return
        if self._implausible(captured, G):
            # an outlier (close up a tracker can flip the grasp frame or jump to another
            # surface): not taken, so the prediction goes on and the guard's watchdog counts
            # from the last frame that was; a run of them is a new lock, approached afresh
            self.rejected += 1
            if self.rejected < self.config.relock_frames:
                return
            self.motion.reset()
            if self.phase == "approach":
                self.phase, self._aligned_since, self._frozen = "pregrasp", None, None
        self.rejected = 0
        self._stamp, self._lost = now, False
        G_f = self._smoothed(captured, G)
        # the hand's poses are fixed in the grasp frame: carry them with the smoothed frame
        to_f = G_f @ np.linalg.inv(G)
        self.motion.add(captured, G_f)
        self._frame = (to_f @ wrist, to_f @ pregrasp, G_f)
        self._retarget(now, fresh=True)

    def _smoothed(self, captured: float, G: np.ndarray) -> np.ndarray:
        """An alpha filter on the grasp frame (4,4): the motion's prediction for the capture
        time, moved ``smoothing`` of the way to the measurement (position and rotation). With
        the motion predicted, a steady motion is followed without lag, and a tracker's
        frame-to-frame jitter (millimetres, which at 10 Hz reads as centimetres per second)
        neither shakes the arm nor holds the close gate shut."""
        last = self.motion.last
        a = self.config.smoothing
        if last is None or a >= 1.0:
            return G
        P = self.motion.motion(captured) @ last[1]
        out = np.eye(4)
        out[:3, 3] = P[:3, 3] + a * (G[:3, 3] - P[:3, 3])
        turn = Rotation.from_matrix(G[:3, :3] @ P[:3, :3].T).as_rotvec()
        out[:3, :3] = Rotation.from_rotvec(a * turn).as_matrix() @ P[:3, :3]
        return out

    def _implausible(self, captured: float, G: np.ndarray) -> bool:
        """Whether a frame's grasp frame G (4,4) is farther from the motion's prediction for
        its capture time than the object can have moved (``max_frame_*``)."""
        last = self.motion.last
        if last is None or self._lost:
            return False
        P = self.motion.motion(captured) @ last[1]
        d, a = pose_error(P, G)
        return d > self.config.max_frame_shift or a > self.config.max_frame_turn

    def _retarget(self, now: float, fresh: bool = False) -> None:
        """Predict this instant's wrist and pre-grasp targets and hand one to the guard."""
        if self._frame is None or self._lost:
            return
        wrist, pregrasp, G = self._frame
        M = self.motion.motion(now + self.config.lead_s)
        grasp, pre = M @ wrist, M @ pregrasp
        if self.config.follow == "point" and self._frozen is not None:
            # keep the orientation the approach began with; follow the grasp point only
            base, at = self._frozen
            grasp = base.copy()
            grasp[:3, 3] += (M @ G)[:3, 3] - at
        self.grasp, self.pregrasp = grasp, pre
        if self.phase == "close":
            return
        target = pre if self.phase == "pregrasp" else grasp
        if fresh:
            self.guard.set_target(target, person=grasp[:3, 3], stamp=self._stamp)
        else:
            self.guard.predict(target, person=grasp[:3, 3])

    def tick(self) -> str:
        """One arm cycle; returns the phase."""
        cfg = self.config
        if self.phase == "close" or self.grasp is None:
            if self.phase == "close":
                self.guard.hold("closing")
            else:
                self.guard.tick()  # no target yet: the guard stops the arm
            return self.phase
        now = self.guard.clock()
        self._retarget(now)
        self.guard.tick()
        pose = np.asarray(self.guard.arm.pose(), np.float64)
        moving = self.motion.speed()
        if self.phase == "pregrasp":
            d, a = pose_error(pose, self.pregrasp)
            ok = d < cfg.align_distance and a < cfg.align_angle and not self.guard.lost
            if self._dwell(ok, now, cfg.pregrasp_dwell_s) and moving < cfg.max_target_speed:
                self.phase, self._aligned_since = "approach", None
                if cfg.follow == "point":
                    at = self.motion.motion(now + cfg.lead_s) @ self._frame[2]
                    self._frozen = (self.grasp.copy(), at[:3, 3].copy())
                self.guard.set_target(
                    self.grasp, person=self.grasp[:3, 3], stamp=self._stamp, switch=True
                )
        elif self.phase == "approach":
            d, a = pose_error(pose, self.grasp)
            ok = d < cfg.close_distance and a < cfg.close_angle and not self.guard.lost
            if self._dwell(ok, now, cfg.close_dwell_s) and moving < cfg.close_target_speed:
                self.phase = "close"
                self.close_info = {"distance": d, "angle": a, "target_speed": moving, "t": now}
                self.guard.hold("closing")
        return self.phase

    def _dwell(self, ok: bool, now: float, need_s: float) -> bool:
        """Whether ``ok`` has held without a break for ``need_s`` (s) up to ``now``."""
        if not ok:
            self._aligned_since = None
            return False
        if self._aligned_since is None:
            self._aligned_since = now
        return now - self._aligned_since >= need_s


__all__ = [
    "GuardLimits",
    "HandoverConfig",
    "HandoverController",
    "ServoArm",
    "ServoGuard",
    "TargetMotion",
    "pose_error",
]
