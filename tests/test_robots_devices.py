"""Device adapters against faithful fakes: Inspire on a pty and over pymodbus, ur_rtde and
flexivrdk stand-ins with the real method names."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest
from live import free_port
from robot_fakes import FakeFlexiv, FakeInspireSerial, FakeRTDE, inspire_modbus_server

from multigrasp.client.robots import (
    ConnectionError,
    ProtocolError,
    RobotError,
    SafetyStopError,
    WorkspaceError,
)
from multigrasp.client.robots import inspire as ins
from multigrasp.client.robots.base import from_rotvec_pose, to_quat_pose, to_rotvec_pose


def test_frames_match_the_protocol():
    f = ins.write_frame(1, ins.ANGLE_SET, bytes(12))
    assert f[:2] == b"\xeb\x90" and f[2] == 1 and f[3] == 12 + 3 and f[4] == 0x12
    assert f[5] | (f[6] << 8) == 1486 and f[-1] == sum(f[2:-1]) & 0xFF
    r = ins.read_frame(1, ins.ANGLE_ACT, 12)
    assert list(r[3:8]) == [4, 0x11, 1546 & 0xFF, 1546 >> 8, 12]


@pytest.fixture
def pty_hand():
    dev = FakeInspireSerial()
    hand = ins.InspireHand.serial(dev.port, 115200, 1, timeout=0.1, retries=2)
    yield dev, hand
    hand.close()
    dev.close()


def test_serial_hand_moves_and_reports(pty_hand):
    dev, hand = pty_hand
    hand.set_speeds([1000] * 6)
    hand.set_forces([500, 500, 500, 500, 500, -1])
    hand.set_actuators([200, 300, 400, 500, 600, -1])  # -1: thumb rotation unchanged
    time.sleep(0.3)
    assert hand.actuators().tolist() == [200, 300, 400, 500, 600, 1000]
    assert hand.status().tolist() == [2] * 6
    assert hand.temperatures().tolist() == [31, 32, 33, 34, 35, 36]
    assert hand.errors().tolist() == [0] * 6
    assert not dev.rejected and all(f[:2] == b"\xeb\x90" for f in dev.frames)
    w = [f for f in dev.frames if f[4] == 0x12 and f[5] | (f[6] << 8) == ins.FORCE_SET][0]
    assert w[-3:-1] == b"\xff\xff"  # -1 as int16 LE
    hand.set_posture({n: 1000 for n in ("little", "ring", "middle", "index", "thumb_bend",
                                        "thumb_rotate")})  # fmt: skip
    time.sleep(0.3)
    assert hand.actuators().tolist() == [1000] * 6
    with pytest.raises(ValueError):
        hand.set_actuators([0] * 5)


def test_serial_bad_checksum_is_retried_then_raises(pty_hand):
    dev, hand = pty_hand
    dev.corrupt_next = 1
    assert hand.actuators().shape == (6,)  # one bad reply: the retry succeeds
    dev.corrupt_next = 10
    with pytest.raises(ProtocolError, match="checksum"):
        hand.actuators()


def test_serial_silent_device_raises_in_bounded_time(pty_hand):
    dev, hand = pty_hand
    dev.silent = True
    t0 = time.monotonic()
    with pytest.raises(ConnectionError, match="no answer"):
        hand.status()
    assert time.monotonic() - t0 < 1.5


def test_serial_missing_port_says_what_to_check():
    with pytest.raises(ConnectionError, match="RS-485"):
        ins.InspireHand.serial("/dev/does-not-exist")



def test_modbus_hand_against_a_pymodbus_server():
    port = free_port()
    stop, block = inspire_modbus_server(port)
    try:
        hand = ins.InspireHand.modbus("127.0.0.1", port, timeout=1.0)
        hand.set_actuators([100, 200, 300, 400, 500, -1])
        assert hand.actuators().tolist() == [100, 200, 300, 400, 500, 0]
        assert block.getValues(ins.ANGLE_SET + 1, 6)[5] == 0xFFFF  # -1 sent as two's complement
        assert hand.status().tolist() == [2, 3, 2, 2, 2, 3]  # low byte first
        assert hand.temperatures().tolist() == [0x20, 0x21, 0x22, 0x23, 0x24, 0x25]
        hand.set_forces([300] * 6)
        assert block.getValues(ins.FORCE_SET + 1, 6) == [300] * 6
        hand.close()
    finally:
        stop()
    with pytest.raises(ConnectionError, match="Modbus"):
        ins.InspireHand.modbus("127.0.0.1", free_port(), timeout=0.2, retries=0)


# ------------------------------------------------------------------------------- UR5


@pytest.fixture
def ur(monkeypatch):
    fake = FakeRTDE()
    for name, mod in fake.modules.items():
        monkeypatch.setitem(sys.modules, name, mod)
    return fake


def test_ur_stand_in_uses_real_ur_rtde_names():
    rc = pytest.importorskip("rtde_control")
    rr = pytest.importorskip("rtde_receive")
    for n in FakeRTDE.CONTROL:
        assert hasattr(rc.RTDEControlInterface, n), n
    for n in FakeRTDE.RECEIVE:
        assert hasattr(rr.RTDEReceiveInterface, n), n


def test_ur5_moves_sets_tcp_and_checks_workspace(ur):
    from multigrasp.client.robots.ur5 import UR5Arm

    tcp = from_rotvec_pose([0, 0, 0.012, 0, 0, -np.pi / 2])
    arm = UR5Arm("10.0.0.2", ((0, -0.5, 0), (0.8, 0.5, 0.6)), tcp, payload=(0.6, [0, 0, 0.05]),
                 speed_scale=0.5, watchdog_hz=0)  # fmt: skip
    assert ("setTcp", to_rotvec_pose(tcp)) in ur.calls
    assert ("setPayload", 0.6, [0.0, 0.0, 0.05]) in ur.calls
    assert ("setSpeedSlider", 0.5) in ur.calls
    T = from_rotvec_pose([0.4, 0.1, 0.2, np.pi, 0, 0])
    arm.move_linear(T, 0.25, 1.2)
    assert ur.motions() == [("moveL", to_rotvec_pose(T), 0.25, 1.2, True)]
    assert np.allclose(arm.pose(), T)
    n = len(ur.calls)
    outside = T.copy()
    outside[0, 3] = 1.5
    with pytest.raises(WorkspaceError, match="outside the workspace"):
        arm.move_linear(outside, 0.25, 1.2)
    assert len(ur.motions()) == 1 and len(ur.calls) == n  # nothing sent
    arm.servo(T)
    assert ur.motions()[-1][0] == "servoL" and len(ur.motions()[-1]) == 7
    arm.stop()
    assert ur.calls[-1][0] == "servoStop"
    arm.close()


def test_ur5_estop_mid_motion_and_timeout(ur):
    from multigrasp.client.robots.errors import MotionTimeoutError
    from multigrasp.client.robots.ur5 import UR5Arm

    arm = UR5Arm("10.0.0.2", ((-1, -1, -1), (1, 1, 1)), watchdog_hz=0, poll_s=0.001)
    T = from_rotvec_pose([0.4, 0.1, 0.2, np.pi, 0, 0])
    ur.stall, ur.estop_after = True, 3
    with pytest.raises(SafetyStopError, match="emergency stop"):
        arm.move_linear(T, 0.25, 1.2)
    assert ur.calls[-1][0] == "stopL"
    ur.estop, ur.estop_after = False, None
    with pytest.raises(MotionTimeoutError):
        arm.move_linear(T, 0.25, 1.2, timeout=0.05)
    assert ur.calls[-1][0] == "stopL"


def test_ur5_connection_error_says_what_to_check(ur):
    from multigrasp.client.robots.ur5 import UR5Arm

    with pytest.raises(ConnectionError, match="Remote Control"):
        UR5Arm("unreachable")


# ------------------------------------------------------------------------------- Flexiv


def test_flexiv_nrt_cartesian_mode_tool_and_workspace(monkeypatch):
    fake = FakeFlexiv()
    monkeypatch.setitem(sys.modules, "flexivrdk", fake.module)
    from multigrasp.client.robots.flexiv import FlexivArm

    tcp = from_rotvec_pose([0, 0, 0.015, 0, 0, -np.pi / 2])
    arm = FlexivArm("Rizon4-123456", ((0.2, -0.5, 0), (0.8, 0.5, 0.7)), tcp,
                    payload=(0.7, [0, 0, 0.08]), speed_scale=0.5, poll_s=0.001)  # fmt: skip
    names = [c[0] for c in fake.calls]
    assert names.index("Tool.Add") < names.index("SwitchMode", names.index("Tool.Add"))
    assert ("SwitchMode", "NRT_CARTESIAN_MOTION_FORCE") in fake.calls
    assert ("SetForceControlAxis", "ARMS", [False] * 6) in fake.calls
    add = [c for c in fake.calls if c[0] == "Tool.Add"][0]
    assert np.allclose(add[2], to_quat_pose(tcp)) and add[3] == 0.7
    T = from_rotvec_pose([0.5, 0.1, 0.3, np.pi, 0, 0])
    arm.move_linear(T, 0.2, 1.0)
    ((_, group, pose, v),) = fake.motions()
    assert group == "ARMS" and np.allclose(pose, to_quat_pose(T)) and v == pytest.approx(0.1)
    outside = T.copy()
    outside[2, 3] = -0.2
    with pytest.raises(WorkspaceError):
        arm.move_linear(outside, 0.2, 1.0)
    assert len(fake.motions()) == 1
    fake.estop_released = False
    with pytest.raises(SafetyStopError, match="emergency stop"):
        arm.move_linear(T, 0.2, 1.0)
    arm.close()


def test_missing_sdk_is_a_dependency_error(monkeypatch):
    from multigrasp.client.robots import DependencyError
    from multigrasp.client.robots.flexiv import FlexivArm

    monkeypatch.setitem(sys.modules, "flexivrdk", None)
    with pytest.raises(DependencyError, match="3.11") as e:
        FlexivArm("Rizon4-1")
    assert isinstance(e.value, RobotError)


def test_realsense_adapter_uses_real_sdk_names():
    rs = pytest.importorskip("pyrealsense2")
    for n in ("pipeline", "config", "pointcloud", "spatial_filter", "temporal_filter",
              "hole_filling_filter"):  # fmt: skip
        assert hasattr(rs, n)
    assert hasattr(rs.config, "enable_device") and hasattr(rs.points, "get_texture_coordinates")
    assert hasattr(rs.stream_profile, "get_extrinsics_to")


def test_realsense_capture_deprojects_in_metres(monkeypatch):
    from robot_fakes import FakeRealSense

    from multigrasp.client.robots.realsense import RealSenseCamera

    depth = np.full((48, 64), 0.6)
    depth[:4] = 0.0  # no return: dropped
    fake = FakeRealSense(depth, fx=60.0, fy=60.0)
    monkeypatch.setitem(sys.modules, "pyrealsense2", fake.module)
    with RealSenseCamera("0001", (64, 48, 30), warmup=2) as cam:
        f = cam.capture()
        assert cam.state()["depth_scale_m"] == 0.001
    assert ("enable_device", "0001") in fake.calls and ("stop",) in fake.calls
    assert [c[1] for c in fake.calls if c[0] == "filter"] == [
        "spatial_filter", "temporal_filter", "hole_filling_filter"]  # fmt: skip
    assert f.points.dtype == np.float32 and f.points.shape == (44 * 64, 3)
    assert np.allclose(f.points[:, 2], 0.6)
    u, v = 10, 20  # pixel (u, v) → ((u - cx) z / fx, (v - cy) z / fy, z)
    assert np.allclose(f.points[(v - 4) * 64 + u], [(u - 32) * 0.01, (v - 24) * 0.01, 0.6])
    assert f.colors.shape == f.points.shape and f.color_image.shape == (48, 64, 3)
    assert np.allclose(f.depth_intrinsics, [[60, 0, 32], [0, 60, 24], [0, 0, 1]])
    assert f.depth_to_color[0, 3] == pytest.approx(0.015) and f.timestamp == pytest.approx(1.2345)
