"""The real-cell path end to end on stand-ins: ``connect_cell`` on the UR5 example file opens
``UR5Arm`` (ur_rtde stand-in), ``InspireHand.serial`` (a pty device) and ``RealSenseCamera``
(a pyrealsense2 stand-in seeing a box on the table); ``GraspExecutor`` plans on the box (the
planner in process), sends moveL to the targets the plan implies, closes the hand over RS-485,
finds it closed on air (the fake fingers meet nothing) and records the trial."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from robot_fakes import FakeInspireSerial, FakeRealSense, FakeRTDE
from test_cell_executor import LocalClient

from multigrasp.client.robots.base import from_rotvec_pose
from multigrasp.client.robots.cell import connect_cell, load_cell
from multigrasp.client.robots.executor import GraspExecutor


def _box_depth(w=160, h=120, f=150.0, table=0.66, top=0.58, half=0.03):
    v, u = np.mgrid[0:h, 0:w]
    x, y = (u - w / 2) / f * top, (v - h / 2) / f * top
    d = np.full((h, w), table)
    d[(np.abs(x) < half) & (np.abs(y) < half)] = top
    return d, f


@pytest.fixture
def real_cell(monkeypatch):
    ur = FakeRTDE()
    for name, mod in ur.modules.items():
        monkeypatch.setitem(sys.modules, name, mod)
    depth, f = _box_depth()
    rs = FakeRealSense(depth, fx=f, fy=f)
    monkeypatch.setitem(sys.modules, "pyrealsense2", rs.module)
    dev = FakeInspireSerial()
    cfg = load_cell("ur5-example")
    cfg.hand.address = dev.port
    cfg.camera.stream = [160, 120, 30]
    cell = connect_cell(cfg)
    yield cell, ur, dev
    cell.close()
    dev.close()


def test_real_cell_pick_cycle_on_stand_ins(real_cell):
    from multigrasp.planning.planner import Planner

    cell, ur, dev = real_cell
    client = LocalClient(Planner())
    ex = GraspExecutor(cell, client, plan_options={"num_seeds": 256, "seed": 0, "min_score": 0})
    ex.go_home()
    res = ex.pick()
    assert res.executed and res.reason == "empty" and not res.success
    moves = [from_rotvec_pose(c[1]) for c in ur.motions()]
    cam = cell.config.camera_pose()
    g = res.grasp
    assert np.allclose(moves[0][:3, 3], cell.config.arm.home.matrix4()[:3, 3], atol=1e-6)
    assert np.allclose(moves[1], cam @ g.pregrasp_hand_pose.matrix(), atol=1e-6)
    assert np.allclose(moves[2], cam @ g.hand_pose.matrix(), atol=1e-6)
    # the grasp is at the box, ~4 cm above the table in the base frame (table_z = -0.01)
    assert abs(moves[2][0, 3] + 0.4) < 0.06 and abs(moves[2][1, 3] + 0.45) < 0.06
    assert [c[0] for c in ur.calls if c[0] == "setTcp"]  # the hand mount went to the controller
    # the hand got the grasp posture over RS-485, then opened
    writes = [f for f in dev.frames if f[4] == 0x12 and f[5] | (f[6] << 8) == 1486]
    sent = [list(np.frombuffer(w[7:-1], "<i2")) for w in writes]
    closed = [int(round(g.posture.grasp.actuators[n])) for n in
              ("little", "ring", "middle", "index", "thumb_bend", "thumb_rotate")]  # fmt: skip
    assert closed in sent and sent[-1] == [1000] * 6
    assert client.trials[0][1] is False and client.trials[0][2]["metadata"]["reason"] == "empty"
