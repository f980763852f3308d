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


# ------------------------------------------------------------------------- plate policies
def test_below_cut_executes_a_fallback_grasp_where_nothing_passes_the_cut(sim, planner):
    """With a cut nothing passes (min_score 1), ``none`` stops at no_grasp and moves nothing;
    ``below-cut`` executes the best fallback grasp and records it as below the cut."""
    client = LocalClient(planner)
    cut = {"num_seeds": 256, "seed": 1, "min_score": 1.0}
    none = GraspExecutor(sim.as_cell(), client, source="sim", plan_options=cut)
    res = none.pick()
    assert res.reason == "no_grasp" and not res.executed and sim.arm.commands == []
    ex = _executor(sim, client, plate_policy="below-cut")
    ex.plan_options["min_score"] = 1.0
    assert ex.plan_options["fallback"] == ex.top_k  # every plan asks for them
    res = ex.pick()
    assert res.executed and res.below_cut and not res.looked_again
    assert res.grasp.score < 1.0
    assert client.trials[-1][2]["metadata"]["below_cut"] is True


def test_look_again_needs_a_camera_that_moves(sim, planner):
    with pytest.raises(ValueError, match="wrist camera"):
        _executor(sim, LocalClient(planner), plate_policy="look-again")
    with pytest.raises(ValueError, match="plate_policy"):
        _executor(sim, LocalClient(planner), plate_policy="push")


def _wrist_cell_with_a_cut_box(y: float):
    """The sim-wrist cell at home, one box at world y (m) and the cut-refusing executor."""
    from dataclasses import replace

    from multigrasp.sim.cell import SimCell
    from multigrasp.sim.scenes import make_scene

    cfg = load_cell("sim-wrist")
    cell = SimCell(cfg)
    scene = make_scene(seed=1, num_objects=1, categories=["snack"])
    pose = np.array(scene.poses[0], np.float64)
    pose[1, 3] = y  # the view's border at the table is 0.24 m from its centre
    cell.load(replace(scene, poses=[pose]), seed=1)
    cell.arm.reset(cfg.arm.home.matrix4())
    return cell, pose


def test_look_again_moves_the_wrist_camera_over_the_object_the_border_cuts(planner):
    """A box half out of the wrist camera's view and a cut nothing passes: the executor moves
    the camera parallel to the table until the box is on its axis, plans there and executes
    that plan's best grasp below the cut."""
    cell, pose = _wrist_cell_with_a_cut_box(-0.23)  # the side near the arm's base
    client = LocalClient(planner)
    plans = []
    plan = client.plan
    client.plan = lambda points, **kw: plans.append(kw["camera_pose"]) or plan(points, **kw)
    ex = _executor(cell, client, plate_policy="look-again")
    ex.plan_options["min_score"] = 1.0
    res = ex.pick()
    names = [m[0] for m in res.motions]
    assert res.looked_again and names[0] == "look_again" and len(plans) == 2
    moved = plans[1][:3, 3] - plans[0][:3, 3]
    assert abs(moved[2]) < 2e-3 and np.linalg.norm(moved) > 0.1  # parallel to the table
    home = cell.config.arm.home.matrix4()
    np.testing.assert_allclose(res.motions[0][1][:3, 3] - home[:3, 3], moved,
                               atol=3e-3)  # the TCP moved as far as the camera  # fmt: skip
    box = np.linalg.inv(cell.base_in_world) @ pose[:, 3]  # the box centre, base frame
    assert np.linalg.norm(plans[1][:2, 3] - box[:2]) < 0.05  # now looking down on it
    assert res.executed and res.below_cut
    assert client.trials[-1][2]["metadata"]["looked_again"] is True


def test_a_second_look_out_of_reach_falls_back_below_the_cut(planner):
    """On the far side the look's pose is beyond the UR5's reach: nothing moves for it, and
    the first plan's best grasp below the cut is executed."""
    cell, _ = _wrist_cell_with_a_cut_box(0.23)
    client = LocalClient(planner)
    lines = []
    ex = _executor(cell, client, plate_policy="look-again", log=lines.append)
    ex.plan_options["min_score"] = 1.0
    res = ex.pick()
    assert any("no second look" in s for s in lines)
    assert not res.looked_again and "look_again" not in [m[0] for m in res.motions]
    assert res.executed and res.below_cut


def test_a_second_look_outside_the_workspace_moves_nothing(planner):
    """The near-side look's TCP target lies outside a workspace box that ends short of it:
    refused before anything moves, as every other target is."""
    from dataclasses import replace

    cell, _ = _wrist_cell_with_a_cut_box(-0.23)
    lines = []
    ex = _executor(cell, LocalClient(planner), plate_policy="look-again", log=lines.append)
    ex.plan_options["min_score"] = 1.0
    ex.home_joints()  # home and drop checked against the cell file's box first
    ex.workspace = replace(ex.workspace, lo=(0.4, *ex.workspace.lo[1:]))
    res = ex.pick()
    assert any("no second look" in s and "look_again" in s for s in lines)
    assert not res.looked_again and "look_again" not in [m[0] for m in res.motions]
