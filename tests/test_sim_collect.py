"""Simulated data collection and benchmark (multigrasp.sim.clearing / collect / bench): trials
reach the store with the right shapes and fields, a rerun writes nothing, an interrupted run
resumes to the same set, the bench JSON has its documented keys, and a seed fixes the outcomes.

Run seed 1 is used throughout: its plates 0 and 1 hold one object each, so a few trials cost
a few seconds.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
import trimesh

from multigrasp.cli import main
from multigrasp.hands.hand import get_hand
from multigrasp.models.features import NEIGHBOURS, unpack_neighbourhood
from multigrasp.planning.response import plan_response
from multigrasp.sim.clearing import (
    _THREAD_VARS,
    POLICIES,
    ObjectSource,
    PlateRunner,
    make_plate,
    plate_seed,
)
from multigrasp.sim.collect import collect, trial_id
from multigrasp.trials import TrialStore

SEED, N = 1, 3


def _rows(path) -> list[tuple]:
    with TrialStore(path) as s:
        t = s.read()
    return sorted(
        zip(t.trial_id.tolist(), t.success.tolist(), t.a.tolist(), t.d.tolist(), t.c.tolist(),
            strict=True)
    )  # fmt: skip


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    """An uninterrupted in-process run of N trials."""
    db = tmp_path_factory.mktemp("full") / "trials.db"
    stats = collect(str(db), N, seed=SEED, workers=1, progress=False)
    return db, stats


def test_plates_are_pure_functions_of_the_seed():
    assert plate_seed(SEED, 0) == plate_seed(SEED, 0) != plate_seed(SEED, 1)
    (s1, a), (s2, b) = make_plate(SEED, 2), make_plate(SEED, 2)
    assert s1 == s2 and [o.name for o in a.objects] == [o.name for o in b.objects]
    assert all(np.array_equal(p, q) for p, q in zip(a.poses, b.poses, strict=True))


def test_builtin_categories_select_the_plates_objects():
    _, scene = make_plate(SEED, 3, categories=("adversarial",))
    assert {o.category for o in scene.objects} == {"adversarial"}
    assert ObjectSource("builtin", ("adversarial",)).tag == "builtin-adversarial"
    with pytest.raises(ValueError, match="unknown categories"):
        ObjectSource("builtin", ("cutlery",))


def test_bench_and_collect_refuse_a_folder_without_usable_objects(tmp_path, capsys):
    trimesh.creation.box(extents=(0.1, 0.1, 0.0)).export(tmp_path / "sheet.obj")  # flat
    bench_args = ["sim", "bench", "--objects", str(tmp_path), "--scenes", "1"]
    assert main(bench_args) == 2
    err = capsys.readouterr().err
    assert "skipping" in err and "sheet.obj" in err and "no usable" in err
    db = tmp_path / "t.db"
    args = ["sim", "collect", "--trials", "3", "--out", str(db)]
    args += ["--objects", str(tmp_path / "nope")]
    assert main(args) == 2
    assert "not a directory" in capsys.readouterr().err and not db.exists()


def test_no_grasp_stage_names_the_first_stage_that_ran_out():
    from multigrasp.sim.clearing import no_grasp_stage

    assert no_grasp_stage({"seeds": 0}) == "surface"
    assert no_grasp_stage({"seeds": 9, "seeds_feasible": 0}) == "width"
    assert no_grasp_stage({"seeds": 9, "seeds_feasible": 0, "cut_pruned_seeds": 9}) == "cut"
    assert no_grasp_stage({"seeds": 9, "seeds_feasible": 5, "seeds_in_cone": 0}) == "cone"
    assert no_grasp_stage({"seeds_scored": 0}) == "floor"
    assert no_grasp_stage({"seeds_scored": 4, "cut_removed_seeds": 4}) == "cut"
    assert no_grasp_stage({"seeds_scored": 4, "candidates": 4, "collision_removed": 4}) == (
        "collision"
    )


def test_clearing_categories_select_plates_and_collect_ids(tmp_path):
    _, scene = make_plate(SEED, 2, categories=("open", "flat"))
    assert {o.category for o in scene.objects} <= {"open", "flat"}
    assert ObjectSource("builtin", ("bottle",)).tag == "builtin-bottle"


def test_bench_rejects_unknown_category_and_missing_weights(tmp_path, capsys):
    args = ["sim", "bench", "--scenes", "1", "--workers", "1"]
    assert main([*args, "--categories", "cutlery"]) == 2
    assert "unknown categories" in capsys.readouterr().err
    assert main([*args, "--weights", str(tmp_path / "none")]) == 2
    assert "not a directory" in capsys.readouterr().err


def test_collect_writes_trials_with_shapes_and_fields(full):
    db, stats = full
    assert stats.trials == stats.written == N and stats.present == 0
    hand = get_hand("inspire")
    with TrialStore(db) as s:
        t = s.read("inspire")
    assert len(t) == N
    A, D = t.features.shape[1:3]
    assert t.features.shape == (N, A, D, 2) and t.features.dtype == np.float32
    assert np.isfinite(t.features).all() and A > 1 and D > 1
    assert ((t.a >= 0) & (t.a < A)).all() and ((t.d >= 0) & (t.d < D)).all()
    assert ((t.c >= 0) & (t.c < len(hand.grasp_types))).all()
    assert set(t.source) == {"sim"} and set(t.hand) == {"inspire"}
    for tid, meta in zip(t.trial_id, t.metadata, strict=True):
        m = json.loads(meta)
        for key in ("object_id", "object_name", "category", "scene_seed", "reason", "hand"):
            assert key in m, key
        assert m["hand"] == "inspire" and m["policy"] == "explore"
        assert m["scene_seed"] == plate_seed(SEED, m["scene_index"])
        assert tid == trial_id("inspire", "builtin", SEED, m["scene_index"], m["trial"])
        assert (m["reason"] == "ok") == bool(t.success[list(t.trial_id).index(tid)])
        local = unpack_neighbourhood(m["neighbourhood"])  # the ablation's input
        assert local.shape == (NEIGHBOURS, 3) and np.isfinite(local).all()
        assert np.abs(local[0]).max() < 0.1  # nearest first: the seed's own voxel


def test_collect_accounts_worker_time_by_stage(full):
    _, stats = full
    assert set(stats.stage_s) == {"render", "plan", "trial", "other"}
    assert all(v > 0 for v in stats.stage_s.values())
    # one in-process worker: its plates' time is within the call's wall clock
    assert sum(stats.stage_s.values()) <= stats.wall_s


def test_second_run_writes_nothing(full):
    db, _ = full
    before = _rows(db)
    again = collect(str(db), N, seed=SEED, workers=1, progress=False)
    assert again.written == 0 and again.present == N and again.plates_cleared == 0
    assert _rows(db) == before


def test_kill_and_resume_gives_the_uninterrupted_set(full, tmp_path):
    db = tmp_path / "resumed.db"

    class Killed(Exception):
        pass

    def kill_after_one(trial, created):
        raise Killed  # the process dies right after the first trial is committed

    with pytest.raises(Killed):
        collect(str(db), N, seed=SEED, workers=1, progress=False, on_trial=kill_after_one)
    assert len(_rows(db)) == 1
    small = collect(str(db), N - 1, seed=SEED, workers=1, progress=False)  # a smaller N
    assert small.trials == N - 1
    resumed = collect(str(db), N, seed=SEED, workers=1, progress=False)
    assert resumed.trials == N and resumed.written + len(_rows(db)) - resumed.written == N
    ids = [r[0] for r in _rows(db)]
    assert ids == [r[0] for r in _rows(full[0])] and len(set(ids)) == N  # none twice or lost
    assert _rows(db) == _rows(full[0])  # same outcomes (the planner is seeded per attempt)


def test_two_workers_write_the_same_trials(full, tmp_path):
    db = tmp_path / "pool.db"
    stats = collect(str(db), N, seed=SEED, workers=2, progress=False)
    assert stats.written == N
    assert _rows(db) == _rows(full[0])


def test_worker_thread_limits_hold_while_the_runner_is_open(monkeypatch):
    # The executor spawns workers on demand, any time a plate is submitted: a worker spawned
    # after the limits were lifted ran multi-threaded BLAS whose spinning server stole the
    # other worker's core.
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    with PlateRunner(SEED, POLICIES["explore"], ObjectSource(), workers=2):
        assert all(os.environ[k] == "1" for k in _THREAD_VARS)
    assert os.environ["OMP_NUM_THREADS"] == "7" and "OPENBLAS_NUM_THREADS" not in os.environ


def test_bench_json_has_the_documented_keys(tmp_path):
    out = tmp_path / "bench.json"
    args = ["sim", "bench", "--policy", "two-finger", "--scenes", "1", "--seed", str(SEED)]
    assert main([*args, "--workers", "1", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    for key in ("policy", "success_rate", "trials", "successes", "per_category",
                "picks_per_hour", "picks_per_hour_robot", "plan_ms_median", "completion",
                "cleared_plates", "no_grasp", "fallback", "max_failures"):  # fmt: skip
        assert key in r, key
    assert r["completion"] == r["picked"] / r["objects_total"]
    # planning costs the cell time too: counting it can only lower picks per hour
    assert r["picks_per_hour"] <= r["picks_per_hour_robot"]
    cats = r["per_category"].values()
    assert sum(c["objects"] for c in cats) == r["objects_total"]
    assert sum(c["picked"] for c in cats) == r["picked"]
    assert r["policy"] == "two-finger" and r["hand"] == "parallel_jaw"
    assert r["ranking"] == "antipodal-prior"  # the parallel jaw ships no decision model
    assert 0.0 <= r["success_rate"] <= 1.0 and r["trials"] >= 1
    assert sum(c["trials"] for c in r["per_category"].values()) == r["trials"]
    assert r["picks_per_hour"] >= 0 and r["plan_ms_median"] > 0
    per = r["per_object"].values()
    assert sum(c["trials"] for c in per) == r["trials"]
    assert sum(c["picked"] for c in per) == r["picked"]
    assert sum(c["instances"] for c in per) == r["objects_total"]


def test_bench_on_a_folder_reports_each_object(tmp_path, capsys):
    import trimesh

    folder = tmp_path / "meshes"
    folder.mkdir()
    trimesh.creation.box(extents=(0.05, 0.04, 0.06)).export(folder / "carton.obj")
    trimesh.creation.cylinder(radius=0.03, height=0.1).export(folder / "tin.obj")
    out = tmp_path / "bench.json"
    args = ["sim", "bench", "--policy", "explore", "--objects", str(folder), "--scenes", "2"]
    assert main([*args, "--workers", "1", "--seed", str(SEED), "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert set(r["per_object"]) <= {"carton", "tin", "unknown"} and r["objects_total"] >= 2
    assert sum(c["instances"] for c in r["per_object"].values()) == r["objects_total"]
    report = capsys.readouterr().out
    assert "on plates" in report and ("carton" in report or "tin" in report)


def test_same_seed_same_outcomes():
    from multigrasp.sim.bench import bench

    keys = ("success_rate", "trials", "successes", "per_category", "reasons", "picked")
    a, b = (bench("explore", scenes=2, seed=SEED, workers=1) for _ in range(2))
    assert {k: a[k] for k in keys} == {k: b[k] for k in keys}


def _assert_own_ids_and_resume(db, policy: str, stored: str) -> None:
    """Two trials of ``collect(policy=...)`` carry the policy's stored name in their metadata
    and ids (so they never collide with an exploration run); a rerun writes nothing."""
    stats = collect(str(db), 2, seed=SEED, workers=1, progress=False, policy=policy)
    assert stats.written == 2
    with TrialStore(db) as s:
        t = s.read("inspire")
    for tid, meta in zip(t.trial_id, t.metadata, strict=True):
        m = json.loads(meta)
        assert m["policy"] == stored
        assert tid == trial_id(
            "inspire", "builtin", SEED, m["scene_index"], m["trial"], m["policy"]
        )
        assert f"-builtin-{stored}-s1-" in tid
    before = _rows(db)
    again = collect(str(db), 2, seed=SEED, workers=1, progress=False, policy=policy)
    assert again.written == 0 and _rows(db) == before


def test_on_policy_collection_has_its_own_ids_and_resumes(tmp_path, capsys):
    """``--policy model``: the shipped model ranks, one of its top 5 is executed; its trial ids
    name the policy (so they never collide with an exploration run), and a rerun writes
    nothing (the draw among the top 5 is seeded per attempt)."""
    db = tmp_path / "onpolicy.db"
    _assert_own_ids_and_resume(db, "model", "model-sample")
    with pytest.raises(ValueError, match="unknown collection policy"):
        collect(str(db), 1, seed=SEED, workers=1, progress=False, policy="random")
    args = ["sim", "collect", "--trials", "1", "--out", str(db), "--policy", "model"]
    assert main([*args, "--weights", str(tmp_path)]) == 2  # no inspire/ checkpoint there
    assert "checkpoint directory" in capsys.readouterr().err
    args = ["sim", "collect", "--trials", "1", "--out", str(db), "--weights", str(tmp_path)]
    assert main(args) == 2  # --weights only with --policy model
    assert "--weights needs --policy model" in capsys.readouterr().err


def test_active_collection_has_its_own_ids_and_resumes(tmp_path, capsys):
    """``--policy uncertain``: exploration with each seed's type drawn by the shipped model's
    uncertainty; its trial ids name the policy, a rerun writes nothing (the draws are seeded
    per attempt), and it needs a loadable checkpoint."""
    db = tmp_path / "active.db"
    _assert_own_ids_and_resume(db, "uncertain", "explore-uncertain")
    args = ["sim", "collect", "--trials", "1", "--out", str(db), "--policy", "uncertain"]
    assert main([*args, "--weights", str(tmp_path)]) == 2  # no inspire/ checkpoint there
    assert "checkpoint directory" in capsys.readouterr().err


def test_fallback_executes_the_best_grasp_below_the_cut_and_the_stop_rule_holds():
    """With a cut nothing passes (min_score 1), ``fallback="none"`` executes nothing and every
    attempt counts towards the stop rule; ``"below-cut"`` executes the best grasp below the
    cut instead, every such trial marked as a fallback."""
    from multigrasp.sim.bench import bench

    kw = dict(scenes=1, seed=SEED, workers=1, min_score=1.0)
    none = bench("model", max_failures=2, **kw)
    assert none["trials"] == 0 and none["no_grasp"] == 2  # two empty plans end the plate
    assert none["fallback"] == "none" and none["max_failures"] == 2
    # the cut is what ran out, and nothing was picked: every object is still there
    assert none["no_grasp_stages"] == {"cut": 2}
    assert sum(none["left"].values()) == none["objects_total"]
    below = bench("model", fallback="below-cut", **kw)
    assert below["trials"] >= 1 and below["fallback_trials"] == below["trials"]
    assert below["fallback_successes"] == below["successes"]
    assert below["fallback_stages"] == {"cut": below["fallback_trials"]}
    assert sum(below["left"].values()) == below["objects_total"] - below["picked"]
    with pytest.raises(ValueError, match="max_failures"):
        bench("model", max_failures=0, **kw)
    with pytest.raises(ValueError, match="fallback"):
        bench("model", fallback="push", **kw)


def _recording_plans(monkeypatch) -> list[dict]:
    """The keyword arguments of every plan the in-process worker makes (a call-recording
    stand-in around the real ``Planner.plan``)."""
    from multigrasp.planning.pipeline import Planner

    calls: list[dict] = []
    real = Planner.plan

    def plan(self, points, **kw):
        calls.append(kw)
        return real(self, points, **kw)

    monkeypatch.setattr(Planner, "plan", plan)
    return calls


def test_wider_plans_again_with_the_wider_search_and_marks_what_it_found(monkeypatch):
    """With a cut nothing passes (min_score 1), ``fallback="wider"`` plans each attempt a
    second time with the wider search and one fallback grasp asked for, and executes that."""
    from multigrasp.sim import clearing
    from multigrasp.sim.bench import bench

    calls = _recording_plans(monkeypatch)
    r = bench("model", scenes=1, seed=SEED, workers=1, min_score=1.0, fallback="wider")
    firsts, seconds = calls[0::2], calls[1::2]
    assert len(firsts) == len(seconds) >= 1
    assert all(c["num_seeds"] == clearing.PLAN_SEEDS and "fallback" not in c for c in firsts)
    for c in seconds:
        assert {k: c[k] for k in clearing.WIDER_SEARCH} == clearing.WIDER_SEARCH
        assert c["fallback"] == 1 and c["min_score"] == 1.0 and c["seed"] is not None
    assert r["fallback"] == "wider" and r["trials"] >= 1
    assert r["wider_trials"] == r["fallback_trials"] == r["trials"]  # all from below the cut
    assert r["wider_successes"] == r["fallback_successes"] == r["successes"]


def test_plan_options_reach_every_plan_and_bad_ones_are_refused(monkeypatch, capsys):
    from multigrasp.sim.bench import bench

    calls = _recording_plans(monkeypatch)
    r = bench("model", scenes=1, seed=SEED, workers=1, plan_options={"centroid_scale": 0.03})
    assert calls and all(c["centroid_scale"] == 0.03 for c in calls)
    assert r["plan_options"] == {"centroid_scale": 0.03}
    with pytest.raises(ValueError, match="centroid_scal"):
        bench("model", scenes=1, seed=SEED, workers=1, plan_options={"centroid_scal": 1})
    with pytest.raises(ValueError, match="itself"):
        bench("model", scenes=1, seed=SEED, workers=1, plan_options={"seed": 3})
    with pytest.raises(ValueError, match="centroid_scale"):
        bench("model", scenes=1, seed=SEED, workers=1, plan_options={"centroid_scale": -1})
    # the CLI reads NAME=VALUE as JSON where it parses, and refuses a malformed pair
    args = ["sim", "bench", "--scenes", "1", "--workers", "1", "--seed", str(SEED)]
    assert main([*args, "--plan-option", "contact_check=false"]) == 0
    assert calls[-1]["contact_check"] is False
    assert main([*args, "--plan-option", "contact_check"]) == 2
    assert "NAME=VALUE" in capsys.readouterr().err


def _cloud_with_box(x0: float) -> np.ndarray:
    """Camera-frame cloud: a table 0.6 m away filling the view (tangents ±0.5) and the top
    of a 5 cm box whose x (camera frame) spans x0 .. x0 + 0.035."""
    u, v = np.meshgrid(np.linspace(-0.5, 0.5, 300), np.linspace(-0.5, 0.5, 300))
    table = np.stack([0.6 * u.ravel(), 0.6 * v.ravel(), np.full(u.size, 0.6)], 1)
    x, y = np.meshgrid(np.linspace(x0, x0 + 0.035, 30), np.linspace(-0.03, 0.03, 40))
    top = np.stack([x.ravel(), y.ravel(), np.full(x.size, 0.55)], 1)
    return np.concatenate([table, top]).astype(np.float32)


def test_look_again_points_a_second_view_at_the_object_the_border_cuts():
    """An empty plan's ``look_again`` is the cut object points' mean; the camera moved there
    (parallel to the table, same direction and height) sees the cut part on its axis."""
    from multigrasp.planning.look_again import look_again_pose
    from multigrasp.planning.pipeline import Planner
    from multigrasp.sim.camera import look_at
    from multigrasp.sim.clearing import second_look

    planner = Planner(weights_dir=None)
    pose = look_at((0.02, -0.01, 0.6), (0.02, -0.01, 0.0), up=(0.0, 1.0, 0.0))
    kw = dict(camera_pose=pose, min_score=1.0, num_seeds=64)  # the cut refuses every grasp
    middle = planner.plan(_cloud_with_box(-0.02), **kw)
    assert len(middle.grasps) == 0 and middle.look_again is None  # nothing cut
    cloud = _cloud_with_box(0.24)  # reaches the right edge (tangent 0.5 at 0.55 m)
    res = planner.plan(cloud, **kw)
    assert res.look_again is not None and res.counts["border_cut_points"] >= 4
    moved = second_look(res, pose)
    assert moved is not None
    np.testing.assert_allclose(moved[:3, :3], pose[:3, :3])  # the same view direction
    assert moved[2, 3] == pytest.approx(pose[2, 3])  # at the same height, moved sideways
    edge = cloud[(cloud[:, 2] < 0.58) & (cloud[:, 0] > 0.25)].mean(axis=0)
    world = pose[:3, :3] @ edge + pose[:3, 3]
    seen = np.linalg.inv(moved) @ np.append(world, 1.0)  # the cut part, from the new pose
    assert np.hypot(seen[0], seen[1]) < 0.02  # near the new optical axis
    # in the world frame the response carries the same point, mapped through camera_pose
    body = plan_response(planner.plan(cloud, frame="world", **kw))
    assert body["look_again"]["frame"] == "world"
    np.testing.assert_allclose(body["look_again"]["position"],
                               pose[:3, :3] @ res.look_again + pose[:3, 3], atol=1e-5)  # fmt: skip
    assert "border_cut_points" in {d["code"] for d in body["diagnostics"]}
    assert body["look_again"]["cut_points"] == res.counts["border_cut_points"]
    from multigrasp.service import schemas

    schemas.PlanResponse.model_validate(body)
    assert plan_response(middle)["look_again"] is None
    # a tilted camera: the axis meets the point at the point's height; a level one never does
    tilt = look_at((0.3, -0.2, 0.5), (0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0))
    p = np.array([0.1, 0.05, 0.03])
    m = look_again_pose(tilt, p)
    eye, axis = m[:3, 3], m[:3, 2]
    np.testing.assert_allclose(eye + axis * (p[2] - eye[2]) / axis[2], p, atol=1e-9)
    level = look_at((0.0, 0.0, 0.3), (1.0, 0.0, 0.3), up=(0.0, 0.0, 1.0))
    assert look_again_pose(level, p) is None


def test_look_again_executes_from_below_the_cut_and_reports_it():
    """With a cut nothing passes (min_score 1), every executed trial comes from below the cut,
    from a second look where the border cut an object, else from the first cloud."""
    from multigrasp.sim.bench import bench

    r = bench("model", scenes=2, seed=SEED, workers=1, min_score=1.0, fallback="look-again")
    assert r["fallback"] == "look-again" and r["trials"] >= 1
    assert r["fallback_trials"] == r["trials"] and r["wider_trials"] <= r["trials"]
