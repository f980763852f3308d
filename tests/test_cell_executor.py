"""GraspExecutor against the simulated cell (MuJoCo twins), planner in process behind an
SDK-shaped client: a success, a miss, a timeout, an unreachable grasp, an e-stop mid-motion,
and a motion outside the workspace that moves nothing."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from multigrasp.client.robots import SafetyStopError, WorkspaceError  # noqa: E402
from multigrasp.client.robots.cell import load_cell  # noqa: E402
from multigrasp.client.robots.executor import GraspExecutor, judge_grasp  # noqa: E402
from multigrasp.client.types import GraspSet, TrialReceipt  # noqa: E402


class LocalClient:
    """``GraspClient.plan`` / ``record_trial`` over an in-process Planner (same response
    body as the service); ``shift`` (3,) m moves every planned pose in the camera frame."""

    def __init__(self, planner, shift=None):
        self.planner, self.shift, self.trials = planner, shift, []

    def plan(self, points, hand="inspire", top_k=5, **opts):
        from multigrasp.planning.response import plan_response

        body = plan_response(self.planner.plan(points, hand=hand, top_k=top_k, **opts))
        if self.shift is not None:
            for g in body["grasps"]:
                for k in ("hand_pose", "pregrasp_hand_pose", "grasp_pose"):
                    g[k]["position"] = (np.asarray(g[k]["position"]) + self.shift).tolist()
        return GraspSet.from_response(body)

    def record_trial(self, grasp, success, **kw):
        self.trials.append((grasp, success, kw))
        return TrialReceipt(trial_id=kw["trial_id"], created=True, hand=grasp.hand,
                            count=len(self.trials))  # fmt: skip


@pytest.fixture(scope="module")
def planner():
    from multigrasp.planning.planner import Planner

    return Planner()


@pytest.fixture
def sim():
    from multigrasp.sim.cell import SimCell
    from multigrasp.sim.scenes import make_scene

    cell = SimCell(load_cell("sim"))
    cell.load(make_scene(seed=1, num_objects=1, categories=["snack"]), seed=1)  # a flat box
    return cell


def _executor(sim, client, **kw):
    state = {}

    def truth(step):
        if step == "lifted":
            state["held"] = sim.held_object()
            return state["held"]
        return state["held"] >= 0 and state["held"] in sim.remove_fallen()

    return GraspExecutor(sim.as_cell(), client, source="sim", truth=truth,
                         plan_options={"num_seeds": 256, "seed": 1}, **kw)  # fmt: skip


def test_judge_from_hand_feedback():
    pre, tgt = np.array([0, 0, 700, 700, 900, 80]), np.array([0, 0, 450, 450, 450, 80])
    on = judge_grasp(np.array([2, 2, 3, 3, 3, 2]), np.array([0, 0, 530, 520, 840, 80]), tgt,
                     pre, np.array([0, 0, 1000, 1000, 1000, 300]), 1000)  # fmt: skip
    air = judge_grasp(np.array([2] * 6), tgt, tgt, pre, np.array([0, 0, 5, 8, 30, 0]), 1000)
    assert on and not air


def test_success_is_picked_placed_and_recorded(sim, planner):
    client = LocalClient(planner)
    res = _executor(sim, client).pick()
    assert res.executed and res.reason == "ok" and res.success and res.judged
    assert sim.world.removed.all()  # the object went to the drop pose, off the table
    assert len(client.trials) == 1 and client.trials[0][1] is True
    names = [m[0] for m in res.motions]
    assert names[:3] == ["pregrasp", "approach", "lift"] and "place" in names


def test_miss_closes_on_air_and_is_recorded_as_failure(sim, planner):
    client = LocalClient(planner, shift=np.array([0.0, 0.0, -0.12]))  # camera z: 12 cm short
    res = _executor(sim, client).pick()
    assert res.executed and not res.success and res.reason == "empty"
    assert len(client.trials) == 1 and client.trials[0][1] is False
    assert not sim.world.removed.any()


def test_timeout_stops_the_arm_and_opens_the_hand(sim, planner):
    sim.config.safety.step_timeout = 0.05
    client = LocalClient(planner)
    res = _executor(sim, client).pick()
    assert res.reason == "timeout" and not res.success
    assert (sim.hand.target == 1000).all()
    assert client.trials[0][2]["metadata"]["reason"] == "timeout"


def test_unreachable_grasp_moves_nothing(sim, planner):
    client = LocalClient(planner)
    ex = _executor(sim, client)
    ex.home_joints()
    ex.kinematics.position_tolerance = -1.0  # from now on no IK answer is close enough
    start = sim.arm.pose()
    res = ex.pick()
    assert not res.executed and res.reason == "unreachable" and res.skipped["unreachable"] >= 1
    assert sim.arm.commands == [] and np.allclose(sim.arm.pose(), start, atol=1e-3)
    assert client.trials == []


def test_estop_mid_motion_stops_opens_and_propagates(sim, planner):
    client = LocalClient(planner)
    ex = _executor(sim, client)
    sim.arm.inject_estop(0.2)
    with pytest.raises(SafetyStopError, match="emergency stop"):
        ex.pick()
    assert ex.last.reason == "safety_stop" and sim.arm.estopped
    assert (sim.hand.target == 1000).all()
    assert client.trials[0][2]["metadata"]["reason"] == "safety_stop"
    with pytest.raises(SafetyStopError):  # nothing moves until the e-stop is released
        sim.arm.move_linear(sim.arm.pose(), 0.1, 1.0)


def test_moving_outside_the_workspace_moves_nothing(sim):
    start = sim.arm.pose()
    t0 = sim.clock()
    for axis, value in ((0, 2.0), (1, -1.5), (2, -0.3), (2, 1.5)):
        T = start.copy()
        T[axis, 3] = value
        with pytest.raises(WorkspaceError):
            sim.arm.move_linear(T, 0.5, 1.0)
        with pytest.raises(WorkspaceError):
            sim.arm.servo(T)
    assert sim.arm.commands == [] and sim.clock() == t0
    assert np.allclose(sim.arm.pose(), start)


def test_dry_run_plans_and_sends_nothing(sim, planner):
    client = LocalClient(planner)
    lines = []
    res = _executor(sim, client, dry_run=True, log=lines.append).pick()
    assert res.reason == "dry_run" and not res.executed and client.trials == []
    assert sim.arm.commands == [] and any("[dry-run] pregrasp" in s for s in lines)


def test_declined_confirmation_moves_nothing(sim, planner):
    from multigrasp.client.robots import RobotError

    asked = []
    ex = _executor(sim, LocalClient(planner), confirm=lambda text: asked.append(text) or False)
    with pytest.raises(RobotError, match="declined"):
        ex.go_home()
    assert asked and "home" in asked[0] and sim.arm.commands == []
