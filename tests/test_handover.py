"""The hand-over executor (client.robots.handover) against a call-recording arm, and the
simulated hand-over's parts (sim.handover)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from multigrasp.client.robots.handover import (
    GuardLimits,
    HandoverConfig,
    HandoverController,
    ServoArm,
    ServoGuard,
    pose_error,
)


class FakeArm:
    """A ServoArm stand-in: records every call; its pose follows a servo command at once."""

    def __init__(self, pose: np.ndarray | None = None):
        self.T = np.eye(4) if pose is None else pose.copy()
        self.calls: list[tuple[str, np.ndarray | None]] = []

    def pose(self) -> np.ndarray:
        return self.T.copy()

    def servo(self, T: np.ndarray) -> None:
        self.calls.append(("servo", T.copy()))
        self.T = T.copy()

    def stop(self) -> None:
        self.calls.append(("stop", None))


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _pose(x: float, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
    T[:3, 3] = [x, y, z]
    return T


def test_guard_limits_speed_step_and_turn():
    assert isinstance(FakeArm(), ServoArm)
    arm, clock = FakeArm(), Clock()
    lim = GuardLimits(rate_hz=100.0, max_speed=0.2, near_speed=0.05, max_angular_speed=1.0)
    guard = ServoGuard(arm, lim, clock=clock)
    target = _pose(0.5, yaw=1.0)
    guard.set_target(target, person=[5.0, 0.0, 0.0])  # the person is far away
    steps, turns = [], []
    for _ in range(50):
        clock.t += 0.01
        guard.set_target(target, person=[5.0, 0.0, 0.0])
        before = arm.pose()
        cmd = guard.tick()
        d, a = pose_error(before, cmd)
        steps.append(d)
        turns.append(a)
    # exactly one command per tick, each within the speed (0.2 m/s · 10 ms) and turn limits
    assert [c[0] for c in arm.calls] == ["servo"] * 50
    assert max(steps) <= 0.002 + 1e-9 and max(turns) <= 0.01 + 1e-9
    # position and orientation move by one fraction: the path is straight between the poses
    p = arm.pose()
    frac = p[0, 3] / 0.5
    yaw = Rotation.from_matrix(p[:3, :3]).as_euler("xyz")[2]
    assert frac > 0 and abs(yaw - frac * 1.0) < 1e-6


def test_guard_is_slower_near_the_person():
    lim = GuardLimits(max_speed=0.25, near_speed=0.05, near_distance=0.1, slow_distance=0.3)
    assert lim.speed_at(0.05) == pytest.approx(0.05)
    assert lim.speed_at(0.2) == pytest.approx(0.15)
    assert lim.speed_at(1.0) == pytest.approx(0.25)
    arm, clock = FakeArm(), Clock()
    guard = ServoGuard(arm, lim, clock=clock)
    guard.set_target(_pose(0.5), person=[0.05, 0.0, 0.0])  # the wrist is at the person's hand
    cmd = guard.tick()
    assert cmd[0, 3] == pytest.approx(0.05 / lim.rate_hz)


def test_guard_stops_when_lost_stale_or_jumping():
    arm, clock = FakeArm(), Clock()
    guard = ServoGuard(arm, GuardLimits(watchdog_s=0.2, max_target_jump=0.05), clock=clock)
    assert guard.tick() is None and guard.reason == "no target"
    guard.set_target(_pose(0.1))
    assert guard.tick() is not None
    guard.set_target(_pose(0.1), lost=True)
    assert guard.tick() is None and guard.reason == "lost" and arm.calls[-1][0] == "stop"
    n = len(arm.calls)
    assert guard.tick() is None and len(arm.calls) == n  # one stop, not one per tick
    guard.set_target(_pose(0.1))
    assert guard.tick() is not None
    clock.t = 0.5  # no fresh target for 0.5 s
    assert guard.tick() is None and guard.reason == "watchdog"
    guard.set_target(_pose(0.1))
    assert guard.tick() is not None
    assert not guard.set_target(_pose(0.3))  # a 20 cm jump: refused, the arm stops
    assert guard.tick() is None and guard.reason == "target jumped"
    assert guard.set_target(_pose(0.3))  # the next frame's target is taken from where it is
    start = arm.pose()
    cmd = guard.tick()
    assert cmd is not None and pose_error(start, cmd)[0] <= guard.limits.max_step + 1e-9


def test_controller_runs_the_phases():
    arm, clock = FakeArm(_pose(-0.3)), Clock()
    guard = ServoGuard(arm, GuardLimits(max_speed=0.5, near_speed=0.5), clock=clock)
    ctl = HandoverController(guard, HandoverConfig(pregrasp_dwell_s=0.05))
    grasp, pre = _pose(0.0, yaw=0.3), _pose(-0.1, yaw=0.3)
    phases = []
    for k in range(400):
        clock.t = k * 0.01
        if k % 10 == 0:  # 10 Hz perception, a still object
            ctl.on_track(grasp, pre, lost=False, point=grasp[:3, 3])
        phases.append(ctl.tick())
        if phases[-1] == "close":
            break
    assert phases[0] == "pregrasp" and "approach" in phases and phases[-1] == "close"
    d, a = pose_error(arm.pose(), grasp)
    assert d < 0.01 and a < 0.12
    # closing holds the arm: no more servo commands
    n = sum(c[0] == "servo" for c in arm.calls)
    ctl.tick()
    assert sum(c[0] == "servo" for c in arm.calls) == n


def test_controller_waits_while_lost():
    arm, clock = FakeArm(_pose(-0.3)), Clock()
    guard = ServoGuard(arm, clock=clock)
    ctl = HandoverController(guard)
    ctl.on_track(_pose(0.0), _pose(-0.1), lost=True)
    for k in range(50):
        clock.t = k * 0.01
        assert ctl.tick() == "pregrasp"
    assert all(c[0] == "stop" for c in arm.calls)


def test_human_path_is_smooth_and_human_paced():
    from multigrasp.sim.handover import human_path, wrist_camera

    start = _pose(0.0, 0.0, 0.45)
    path, t_end = human_path(np.random.default_rng(3), start, np.array([-1.0, 0.0, 0.0]))
    t = np.arange(0.0, t_end + 1.0, 0.01)
    p = np.array([path(x)[:3, 3] for x in t])
    v = np.linalg.norm(np.diff(p, axis=0), axis=1) / 0.01
    assert v.max() < 0.45  # peak of a half-cosine move at up to 0.25 m/s average
    assert np.abs(np.diff(v)).max() / 0.01 < 5.0  # no jumps in speed
    assert np.allclose(path(0.0), start)
    assert v[t[1:] > t_end + 0.6].max() < 0.05  # the hold: only a tremor
    C = wrist_camera()
    np.testing.assert_allclose(C[:3, :3] @ C[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(C[:3, :3]) == pytest.approx(1.0)


def test_summary_shape():
    from multigrasp.sim.handover import HandoverResult, summarize

    results = [
        HandoverResult(True, "ok", "toy", "a", errors=[0.002, 0.004], update_ms=[20.0]),
        HandoverResult(False, "timeout", "toy", "b", lost_frames=3, frames=10),
        HandoverResult(True, "ok", "snack", "c", errors=[0.01], frames=5),
    ]
    s = summarize(results)
    assert s["trials"] == 3 and s["success_rate"] == pytest.approx(2 / 3, abs=1e-4)
    assert s["categories"]["toy"]["success_rate"] == 0.5
    assert s["tracking_error_mm"]["median"] == pytest.approx(4.0)
    assert s["reasons"] == {"ok": 2, "timeout": 1}
    json.dumps(s)


@pytest.mark.slow
def test_cli_handover_runs(tmp_path):
    from multigrasp.cli import main

    out = tmp_path / "h.json"
    assert main(["sim", "handover", "--trials", "1", "--seed", "2", "--json", str(out)]) == 0
    body = json.loads(out.read_text())
    assert body["trials"] == 1 and set(body) >= {"success_rate", "categories", "tracking_error_mm"}


# ------------------------------------------------------------------------------ servo details
def _turned(angle: float, axis=(0.0, 0.0, 1.0), x: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(angle * np.asarray(axis)).as_matrix()
    T[:3, 3] = [x, 0.0, 0.0]
    return T


def test_guard_limits_rotation_step_and_slows_turns_near_the_person():
    lim = GuardLimits(max_angular_speed=3.0, near_angular_speed=0.5, max_turn_step=0.01)
    assert lim.turn_rate_at(1.0) == pytest.approx(3.0) and lim.turn_rate_at(0.0) == 0.5
    arm, clock = FakeArm(), Clock()
    guard = ServoGuard(arm, lim, clock=clock)
    guard.set_target(_turned(1.0), person=[5.0, 0.0, 0.0])  # far: the step limit binds
    turns = []
    for _ in range(20):
        before = arm.pose()
        turns.append(pose_error(before, guard.tick())[1])
    assert max(turns) == pytest.approx(0.01, abs=1e-9)  # 3 rad/s would allow 0.03 per tick
    arm2 = FakeArm()
    guard2 = ServoGuard(arm2, lim, clock=clock)
    guard2.set_target(_turned(1.0), person=[0.0, 0.0, 0.0])  # at the person: 0.5 rad/s
    assert pose_error(np.eye(4), guard2.tick())[1] == pytest.approx(0.005, abs=1e-9)
    with pytest.raises(ValueError):
        GuardLimits(max_angular_speed=0.5, near_angular_speed=1.0)
    with pytest.raises(ValueError):
        GuardLimits(max_turn_step=0.0)


def test_guard_predictions_keep_the_watchdog_and_the_jump_check():
    arm, clock = FakeArm(), Clock()
    guard = ServoGuard(arm, GuardLimits(watchdog_s=0.2, max_target_jump=0.05), clock=clock)
    assert not guard.predict(_pose(0.01))  # nothing to predict from yet
    guard.set_target(_pose(0.0))
    for k in range(1, 15):  # predictions alone: the frame's stamp stays, the watchdog fires
        clock.t = 0.02 * k
        assert guard.predict(_pose(0.001 * k))
        guard.tick()
    assert guard.reason == "watchdog" and arm.calls[-1][0] == "stop"
    guard.set_target(_pose(0.0))
    assert not guard.predict(_pose(0.08))  # 8 cm from the frame's target: refused, stop
    assert guard.tick() is None and guard.reason == "target jumped"
    assert not guard.predict(_pose(0.0))  # still stopped until a fresh frame
    guard.set_target(_pose(0.0), lost=True)
    assert not guard.predict(_pose(0.0)) and guard.tick() is None and guard.reason == "lost"


def test_target_motion_window_and_prediction():
    from multigrasp.client.robots.handover import TargetMotion

    m = TargetMotion(window_s=0.3, max_horizon_s=0.2)
    assert m.speed() == np.inf and np.allclose(m.motion(1.0), np.eye(4))
    rng = np.random.default_rng(0)
    for k in range(10):  # 5 cm/s along x and 0.5 rad/s about z, 2 mm of jitter
        G = _turned(0.05 * k, x=0.005 * k)
        G[:3, 3] += rng.normal(0.0, 0.002, 3) * [1, 0, 0]
        m.add(0.1 * k, G)
    assert len(m._frames) == 4  # the window
    assert m.speed() == pytest.approx(0.05, abs=0.02)  # a window, not the last noisy pair
    np.testing.assert_allclose(m.spin(), [0.0, 0.0, 0.5], atol=1e-9)
    M = m.motion(0.9 + 0.1)
    last = m.last[1]
    P = M @ last
    assert pose_error(P, last)[1] == pytest.approx(0.05, abs=1e-9)  # turned by spin · dt
    np.testing.assert_allclose(P[:3, 3], last[:3, 3] + m.velocity() * 0.1, atol=1e-12)
    far = m.motion(5.0)  # extrapolated no farther than max_horizon_s
    assert pose_error(far, np.eye(4))[1] == pytest.approx(0.1, abs=1e-9)


def _run(ctl, clock, frames, ticks: int, period: int = 10):
    """Drive a controller at 100 Hz with a frame every ``period`` ticks from ``frames(t)`` →
    (grasp, pregrasp); returns the phases."""
    phases = []
    for k in range(ticks):
        clock.t = k * 0.01
        if k % period == 0:
            g, p = frames(clock.t)
            ctl.on_track(g, p, lost=False, point=g[:3, 3], captured=clock.t)
        phases.append(ctl.tick())
        if phases[-1] == "close":
            break
    return phases


def test_controller_closes_only_when_aligned_for_a_while_and_the_target_is_still():
    arm, clock = FakeArm(_pose(-0.3)), Clock()
    guard = ServoGuard(arm, GuardLimits(max_speed=0.5, near_speed=0.5), clock=clock)
    cfg = HandoverConfig(pregrasp_dwell_s=0.05, close_dwell_s=0.15, close_target_speed=0.03)
    ctl = HandoverController(guard, cfg)

    def sliding(t):  # 5 cm/s along y, forever: never still enough to close
        g = _pose(0.0, 0.05 * t, yaw=0.3)
        return g, g @ _pose(-0.1)

    phases = _run(ctl, clock, sliding, 300)
    assert "close" not in phases and ctl.target_speed == pytest.approx(0.05, abs=1e-3)
    # the approach started (below max_target_speed) and the arm keeps up with the motion:
    # the prediction over the latency puts it on the grasp, not a frame behind it
    assert "approach" in phases
    assert pose_error(arm.pose(), sliding(clock.t)[0])[0] < 0.01

    arm, clock = FakeArm(_pose(-0.3)), Clock()
    guard = ServoGuard(arm, GuardLimits(max_speed=0.5, near_speed=0.5), clock=clock)
    ctl = HandoverController(guard, cfg)
    grasp = _pose(0.0, yaw=0.3)
    phases = _run(ctl, clock, lambda t: (grasp, grasp @ _pose(-0.1)), 400)
    assert phases[-1] == "close"
    d, a = pose_error(arm.pose(), grasp)
    assert d < cfg.close_distance and a < cfg.close_angle
    # it stayed aligned for the dwell before closing: not on the first tick inside
    k_in = next(k for k, p in enumerate(phases) if p == "approach")
    assert len(phases) - k_in >= cfg.close_dwell_s / 0.01
    assert ctl.close_info["distance"] < cfg.close_distance


def test_controller_follows_the_whole_pose_and_refuses_flipped_frames():
    arm, clock = FakeArm(_pose(-0.2)), Clock()
    guard = ServoGuard(arm, GuardLimits(max_speed=0.5, near_speed=0.5), clock=clock)
    ctl = HandoverController(guard, HandoverConfig(pregrasp_dwell_s=0.05, relock_frames=3))

    def turning(t):  # the person turns the object by 0.4 rad over the first 2 s
        g = _turned(0.2 * min(t, 2.0))
        return g, g @ _pose(-0.1)

    phases = _run(ctl, clock, turning, 600)
    assert phases[-1] == "close"
    assert pose_error(arm.pose(), turning(clock.t)[0])[1] < 0.08  # the rotation was followed

    # a frame flipped by a half turn (a tracker's close-up failure) is not taken
    n = len(arm.calls)
    target = guard.target.copy()
    up = _pose(0.0, 0.0, -0.1)  # the pre-grasp on the turn's axis: no position jump
    ctl2 = HandoverController(ServoGuard(FakeArm(), clock=clock), HandoverConfig(relock_frames=3))
    g0 = _pose(0.0)
    for k in range(3):
        ctl2.on_track(g0, g0 @ up, lost=False, captured=0.1 * k, stamp=0.1 * k)
    flipped = _turned(np.pi)
    ctl2.on_track(flipped, flipped @ up, lost=False, captured=0.3, stamp=0.3)
    assert ctl2.rejected == 1 and pose_error(ctl2.guard.target, g0 @ up)[1] < 1e-9
    for k in range(4, 6):  # a run of them is a new lock
        ctl2.on_track(flipped, flipped @ up, lost=False, captured=0.1 * k)
    assert ctl2.rejected == 0 and pose_error(ctl2.guard.target, flipped @ up)[1] < 1e-9
    assert len(arm.calls) == n and np.allclose(guard.target, target)  # the first run untouched


def test_controller_stops_the_arm_when_frames_stop_or_the_track_is_lost():
    arm, clock = FakeArm(_pose(-0.3)), Clock()
    guard = ServoGuard(arm, GuardLimits(watchdog_s=0.3), clock=clock)
    ctl = HandoverController(guard)
    g = _pose(0.0)
    ctl.on_track(g, g @ _pose(-0.1), lost=False, captured=0.0, stamp=0.0)
    for k in range(1, 60):  # no further frame: predictions only, then the watchdog
        clock.t = 0.01 * k
        ctl.tick()
    assert guard.reason == "watchdog" and arm.calls[-1][0] == "stop"
    assert sum(c[0] == "stop" for c in arm.calls) == 1
    ctl.on_track(g, g @ _pose(-0.1), lost=False, captured=clock.t)
    clock.t += 0.01
    ctl.tick()
    assert arm.calls[-1][0] == "servo"
    ctl.on_track(g, g @ _pose(-0.1), lost=True)
    for _ in range(5):
        clock.t += 0.01
        assert ctl.tick() == "pregrasp"
    assert guard.reason == "lost" and arm.calls[-1][0] == "stop"
