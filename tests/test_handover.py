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
