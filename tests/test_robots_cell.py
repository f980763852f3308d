"""Cell files, kinematics and calibration (synthetic pairs with known answers)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation as R

from multigrasp.client.robots import RobotError
from multigrasp.client.robots.cell import load_cell, shipped_cells


def test_shipped_cells_load_and_validate(tmp_path):
    assert {"sim", "sim-wrist", "ur5-example", "flexiv-example"} <= set(shipped_cells())
    sim = load_cell("sim")
    assert sim.simulated and sim.arm.kinematics == "ur5"
    assert load_cell("flexiv-example").camera.mount == "wrist"
    assert load_cell("sim-wrist").simulated and load_cell("sim-wrist").camera.mount == "wrist"
    bad = tmp_path / "bad.yaml"
    bad.write_text(load_cell("ur5-example").to_yaml().replace("camera_to_base", "camera_to_x"))
    with pytest.raises(RobotError, match="invalid cell file"):
        load_cell(bad)
    with pytest.raises(RobotError, match="shipped|give a path"):
        load_cell("no-such-cell")


def test_ur5_kinematics_zero_pose_and_ik_round_trip():
    from multigrasp.client.robots.kinematics import BASE_LINK_FROM_BASE, ArmKinematics

    k = ArmKinematics("ur5")
    T0 = k.forward(np.zeros(6))  # the controller's reading of a UR5 at all-zero joints
    assert np.allclose(T0[:3, 3], [-0.81725, -0.19145, -0.005491], atol=1e-5)
    assert np.allclose((BASE_LINK_FROM_BASE @ T0)[:2, 3], [0.81725, 0.19145], atol=1e-5)
    q = np.array([0.3, -1.2, 1.5, -1.8, -1.57, 0.4])
    T = k.forward(q)
    assert max(k.error(k.inverse(T, q + 0.1), T)) < 1e-3
    far = T.copy()
    far[:3, 3] = [1.5, 0.0, 0.3]
    assert k.reachable(far) is None


def test_rizon4_kinematics_round_trip():
    from multigrasp.client.robots.kinematics import ArmKinematics

    k = ArmKinematics("rizon4")
    assert k.forward(np.zeros(7))[2, 3] == pytest.approx(1.255, abs=1e-3)  # upright
    q = np.array([0.2, 0.5, 0.1, 1.2, 0.0, 0.5, 0.3])
    T = k.forward(q)
    assert max(k.error(k.inverse(T, q), T)) < 1e-3


def _T(rv, t):
    M = np.eye(4)
    M[:3, :3] = R.from_rotvec(rv).as_matrix()
    M[:3, 3] = t
    return M


@pytest.mark.parametrize("mount", ["stand", "wrist"])
def test_hand_eye_recovers_the_camera_within_2mm_half_degree(mount):
    pytest.importorskip("cv2")
    from multigrasp.client.robots.calibration import hand_eye

    rng = np.random.default_rng(3)
    X = (
        _T([0.1, 2.9, 0.2], [0.4, -0.05, 0.62])
        if mount == "stand"
        else _T([0, 0, 1.5], [0.07, 0, 0.03])
    )
    board = (
        _T([0.05, -0.1, 0.3], [0, 0.02, 0.08]) if mount == "stand" else _T([3.1, 0, 0], [0.5, 0, 0])
    )
    F, B = [], []
    for _ in range(15):
        e = [np.pi + rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8), rng.uniform(-1.5, 1.5)]
        Fi = _T(
            R.from_euler("xyz", e).as_rotvec(),
            [rng.uniform(0.3, 0.55), rng.uniform(-0.2, 0.2), rng.uniform(0.15, 0.35)],
        )
        Bi = np.linalg.inv(X) @ (Fi @ board if mount == "stand" else np.linalg.inv(Fi) @ board)
        noise = _T(
            R.from_euler("xyz", rng.normal(0, np.deg2rad(0.2), 3)).as_rotvec(),
            rng.normal(0, 0.001, 3),
        )  # 1 mm / 0.2° on the board poses
        F.append(Fi)
        B.append(Bi @ noise)
    res = hand_eye(F, B, mount)
    err = np.linalg.inv(X) @ res.transform
    assert np.linalg.norm(err[:3, 3]) < 0.002
    assert np.degrees(R.from_matrix(err[:3, :3]).magnitude()) < 0.5
    assert res.n == 15 and res.residual_m < 0.01


def test_charuco_detection_on_a_rendered_board():
    cv2 = pytest.importorskip("cv2")
    from multigrasp.client.robots.calibration import BoardSpec, detect_board, render_board

    spec = BoardSpec((7, 5), 0.04, 0.03)
    img = render_board(spec, 100)  # 700 × 500 px, 0.4 mm per px
    K = np.array([[900.0, 0, 640], [0, 900.0, 360], [0, 0, 1]])
    T_true = _T([0.15, -0.1, 0.05], [-0.12, -0.08, 0.6])
    # warp the board's plane into a 1280×720 view by the homography K [r1 r2 t] (board metres)
    S = np.array([[spec.square / 100, 0, 0], [0, spec.square / 100, 0], [0, 0, 1]])
    H = K @ np.column_stack([T_true[:3, 0], T_true[:3, 1], T_true[:3, 3]]) @ S
    view = cv2.warpPerspective(img, H, (1280, 720), borderValue=255)
    T = detect_board(view, K, None, spec)
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 0.005
    with pytest.raises(RobotError, match="corners"):
        detect_board(np.full((720, 1280), 255, np.uint8), K, None, spec)


def test_robots_package_imports_light():
    import subprocess
    import sys

    code = (
        "import sys, multigrasp.client.robots as r; r.RobotError; r.Workspace;"
        "from multigrasp.client.robots import cell, executor, inspire, ur5, flexiv, realsense;"
        "import multigrasp.planning.look_again;"
        "heavy = {'torch', 'open3d', 'mujoco', 'cv2', 'ikpy', 'rtde_control', 'pyrealsense2',"
        " 'serial', 'pymodbus', 'flexivrdk'} & set(sys.modules); print(sorted(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
