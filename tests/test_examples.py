"""The shipped samples: real simulator renders that plan, sidecars `--camera-pose` reads, and
`multigrasp sim render` reproducing them."""

from __future__ import annotations

import json
import runpy
import sys

import numpy as np
import pytest

from multigrasp.cli import _pose_arg, main
from multigrasp.examples import SAMPLES, sample, sample_path


@pytest.fixture(scope="module")
def planner():
    from multigrasp import Planner

    return Planner()


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_sample_plans(planner, name):
    points, pose = sample(name)
    assert points.dtype == np.float32 and points.shape[1] == 3 and 20_000 <= len(points) <= 60_000
    # Camera frame: the table is 0.4-0.9 m in front of the camera; the pose is rigid.
    assert 0.3 < float(np.median(points[:, 2])) < 0.9
    np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-6)
    result = planner.plan(points, camera_pose=pose, top_k=3)
    assert len(result.grasps) >= 1
    assert bool(result.grasps.collision_free.all())
    # Grasp points lie on the cloud (within a voxel or two of an observed point).
    d = np.linalg.norm(points[None] - result.grasps.translation[:, None], axis=-1).min(1)
    assert float(d.max()) < 0.02


def test_sidecar_forms(tmp_path):
    pose = _pose_arg(str(sample_path("tabletop").with_suffix(".json")))
    assert pose.shape == (4, 4)
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps(pose.tolist()))
    np.testing.assert_array_equal(_pose_arg(str(bare)), pose)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"pose": pose.tolist()}))
    with pytest.raises(Exception, match="camera_pose"):
        _pose_arg(str(bad))


def test_sim_render_reproduces_a_sample(tmp_path, capsys):
    meta = json.loads(sample_path("household").with_suffix(".json").read_text())["source"]
    out = tmp_path / "scene.ply"
    argv = ["sim", "render", "--seed", str(meta["seed"]), "--num-objects"]
    argv += [str(meta["num_objects"]), "--max-points", str(meta["max_points"]), "--out", str(out)]
    argv += ["--categories", *meta["categories"]]
    assert main(argv) == 0
    from multigrasp.planning.cloud_io import load_cloud

    mine, _ = load_cloud(out)
    shipped, pose = sample("household")
    np.testing.assert_array_equal(mine, shipped)
    side = json.loads(out.with_suffix(".json").read_text())
    np.testing.assert_allclose(side["camera_pose"], pose)
    assert main(["plan", str(out), "--camera-pose", str(out.with_suffix(".json")), "--json"]) == 0
    body = json.loads(capsys.readouterr().out)
    assert body["grasps"]


def test_plan_python_script(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["plan_python.py", "household"])
    runpy.run_module("multigrasp.examples.plan_python", run_name="__main__")
    out = capsys.readouterr().out
    assert "grasps in" in out and "approach" in out


def test_sim_render_from_a_mesh_folder(tmp_path):
    import trimesh

    from multigrasp.planning.cloud_io import load_cloud

    meshes = tmp_path / "meshes"
    meshes.mkdir()
    trimesh.creation.box(extents=(0.05, 0.04, 0.08)).export(meshes / "box.obj")
    trimesh.creation.cylinder(radius=0.03, height=0.1).export(meshes / "can.stl")
    out = tmp_path / "folder.ply"
    argv = ["sim", "render", "--objects", str(meshes), "--num-objects", "2", "--seed", "4"]
    assert main([*argv, "--out", str(out)]) == 0
    points, _ = load_cloud(out)
    side = json.loads(out.with_suffix(".json").read_text())
    assert len(points) > 50_000  # a whole frame: no --max-points
    assert set(side["objects"]) <= {"box", "can"} and len(side["objects"]) == 2
    assert np.asarray(side["camera_pose"]).shape == (4, 4)
