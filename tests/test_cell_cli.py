"""``multigrasp cell ...`` entry points: argument errors, check on the simulated cell,
calibrate writing the cell file."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation as R

from multigrasp.cli import main
from multigrasp.client.robots.cell import load_cell


def test_run_rejects_bad_arguments(capsys):
    assert main(["cell", "run", "--config", "no-such", "--server", "http://127.0.0.1:9"]) == 2
    assert "no cell file" in capsys.readouterr().err
    assert main(["cell", "run", "--config", "sim", "--plates", "1",
                 "--server", "http://127.0.0.1:9"]) == 2  # fmt: skip
    assert "not ready" in capsys.readouterr().err
    assert main(["cell", "run", "--config", "sim", "--plates", "1", "--plate-policy", "push",
                 "--server", "http://127.0.0.1:9"]) == 2  # fmt: skip
    assert "below-cut, look-again" in capsys.readouterr().err


def test_check_prints_the_simulated_devices(capsys):
    pytest.importorskip("mujoco")
    assert main(["cell", "check", "--config", "sim"]) == 0
    out = capsys.readouterr().out
    assert "arm (SimArm)" in out and "hand (SimHand)" in out and "camera frame:" in out


def _T(rv, t):
    M = np.eye(4)
    M[:3, :3] = R.from_rotvec(rv).as_matrix()
    M[:3, 3] = t
    return M


def test_calibrate_writes_camera_to_base(tmp_path, capsys):
    pytest.importorskip("cv2")
    cell = tmp_path / "cell.yaml"
    cell.write_text(load_cell("ur5-example").to_yaml())
    X = _T([2.9, 0.1, 0.0], [-0.4, -0.45, 0.65])  # camera -> base
    board = _T([0.1, 0.0, 0.2], [0.0, 0.0, 0.1])  # board -> flange
    rng = np.random.default_rng(3)
    pairs = []
    for _ in range(15):
        e = [np.pi + rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8), rng.uniform(-1.5, 1.5)]
        F = _T(R.from_euler("xyz", e).as_rotvec(), [rng.uniform(-0.5, -0.3),
               rng.uniform(-0.55, -0.35), rng.uniform(0.2, 0.35)])  # fmt: skip
        pairs.append({"flange_pose": F.tolist(),
                      "board_pose": (np.linalg.inv(X) @ F @ board).tolist()})  # fmt: skip
    (tmp_path / "pairs.json").write_text(json.dumps({"pairs": pairs}))
    assert main(["cell", "calibrate", "--config", str(cell), "--pairs",
                 str(tmp_path / "pairs.json")]) == 0  # fmt: skip
    assert "residual" in capsys.readouterr().out
    got = load_cell(cell).transforms.camera_to_base.matrix4()
    assert np.allclose(got, X, atol=1e-4)


def test_run_takes_a_plate_policy_through_the_service(tmp_path, capsys):
    """``cell run --plate-policy``: look-again is refused on a fixed camera, and runs on the
    wrist-camera cell through the HTTP service, its counts in the summary."""
    pytest.importorskip("mujoco")
    from live import live_service

    from multigrasp.service.settings import Settings

    with live_service(Settings(data_dir=tmp_path / "data", pool_size=1)) as url:
        base = ["cell", "run", "--plates", "1", "--seed", "25", "--server", url, "--quiet"]
        assert main([*base, "--config", "sim", "--plate-policy", "look-again"]) == 2
        assert "wrist camera" in capsys.readouterr().err
        out = tmp_path / "run.json"
        args = [*base, "--config", "sim-wrist", "--plate-policy", "look-again", "--json", str(out)]
        assert main(args) == 0
    r = json.loads(out.read_text())
    assert r["plate_policy"] == "look-again" and r["cell"] == "sim-wrist"
    assert r["objects_total"] == 2 and r["trials"] + r["no_grasp"] >= 1
    assert r["fallback_trials"] <= r["trials"] and r["wider_trials"] <= r["trials"]
