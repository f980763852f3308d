"""The planner as a pipeline: stage order, the ranking terms' off switches, the options declared
once (HTTP schema and CLI flags from one model), diagnostics, frames, contact vs opening width."""

from __future__ import annotations

import base64

import numpy as np
import pytest
import trimesh
from fastapi.testclient import TestClient

from multigrasp.cli import build_parser
from multigrasp.errors import CloudUnitsError, InvalidParameterError
from multigrasp.models.train import TrainConfig
from multigrasp.planning.options import DEPRECATED, LIBRARY_ONLY, PlanOptions
from multigrasp.planning.pipeline import Planner
from multigrasp.planning.ranking import TERMS, antipodal_weight, centroid_weight
from multigrasp.planning.response import plan_response
from multigrasp.service import schemas
from multigrasp.service.app import create_app
from multigrasp.service.settings import Settings
from multigrasp.sim.camera import SIM_STREAM, DepthCamera
from multigrasp.sim.objects import SimObject
from multigrasp.sim.scenes import Scene, _camera_pose, make_scene, make_table

FAST = dict(num_seeds=256, seed=3)


@pytest.fixture(scope="module")
def planner() -> Planner:
    return Planner()


@pytest.fixture(scope="module")
def cloud():
    return make_scene(seed=9, num_objects=6).render(np.random.default_rng(9))


def _until(planner: Planner, points, last: str, **kw):
    """The context after the stages up to and including ``last``."""
    ctx = planner.context(points, **kw)
    stages = planner.stages(ctx.options)
    end = next(i for i, s in enumerate(stages) if s.name == last)
    return planner.run(ctx, stages[: end + 1])


# ------------------------------------------------------------------------- stages
def test_stage_lists_and_their_timings(planner: Planner, cloud):
    names = {
        (mode, cc): [s.name for s in planner.stages(PlanOptions(mode=mode, collision_check=cc))]
        for mode in ("exploit", "explore")
        for cc in (True, False)
    }
    head = ["preprocess", "seeds", "representation", "decision"]
    tail = ["verification", "second_pass", "fallback", "contacts", "look_again", "frame"]
    assert names["exploit", True] == [*head, "ranking", "candidates", "collision", *tail]
    assert names["explore", True] == [*head, "candidates", "collision", "verification",
                                      "contacts", "look_again", "frame"]  # fmt: skip
    assert names["exploit", False] == [*head, "ranking", "candidates", "nms", "contacts",
                                       "look_again", "frame"]  # fmt: skip
    res = planner.plan(cloud.points, top_k=3, **FAST)
    assert set(res.timing_ms) == set(names["exploit", True]) | {"total"}
    assert res.timing_ms["total"] == pytest.approx(
        sum(v for k, v in res.timing_ms.items() if k != "total")
    )


def test_a_stage_list_can_be_replaced(cloud):
    class KeepTwo:
        name = "keep_two"

        def run(self, ctx):
            ctx.grasps = ctx.grasps.take(np.arange(min(2, len(ctx.grasps))))

    from multigrasp.planning.pipeline import exploit_stages

    custom = Planner(stages={"exploit": lambda cc: [*exploit_stages(cc), KeepTwo()]})
    res = custom.plan(cloud.points, top_k=5, collision_check=False, **FAST)
    assert len(res.grasps) == 2 and "keep_two" in res.timing_ms


# ------------------------------------------------------------------------- off switches
def test_every_term_has_an_option_and_an_off_switch():
    for term in TERMS:
        assert term.option in PlanOptions.model_fields, term
        assert term.__doc__ and term.name


def test_ranking_weights_and_cut_change_only_their_own_factor(planner: Planner, cloud):
    """Each ranking term, switched off, changes the cell scores by exactly its own factor."""
    base = dict(camera_pose=cloud.camera_pose, min_score=0.0, **FAST)
    on = _until(planner, cloud.points, "ranking", **base)
    s_on = on.scores[0]
    lever = _until(planner, cloud.points, "ranking", centroid_scale=0.0, **base)
    w = centroid_weight(on.scene, on.parts[0].rep.seed_index, on.options.centroid_scale)
    np.testing.assert_allclose(s_on, lever.scores[0] * w[:, None, None, None], rtol=1e-5)
    anti = _until(planner, cloud.points, "ranking", antipodal_scale=0.0, **base)
    a = antipodal_weight(on.parts[0].rep.scores, on.options.antipodal_scale)[..., None]
    np.testing.assert_allclose(s_on, anti.scores[0] * a, rtol=1e-5, atol=1e-7)
    assert (w < 1).any() and (a < 1).any()  # both factors bite on this scene
    cut = _until(planner, cloud.points, "ranking", **{**base, "min_score": None})
    assert cut.counts["min_score"] == 0.5
    np.testing.assert_array_equal(cut.scores[0], np.where(s_on >= 0.5, s_on, 0.0))
    # the floor acts in the decision stage: the cells it removes are those below it
    floor = _until(planner, cloud.points, "decision", min_antipodal=0.0, **base)
    kept = _until(planner, cloud.points, "decision", **base)
    below = (kept.parts[0].rep.scores < kept.options.min_antipodal)[..., None]
    assert (floor.scores[0][np.broadcast_to(below, floor.scores[0].shape)] > 0).any()
    np.testing.assert_array_equal(kept.scores[0], np.where(below, 0.0, floor.scores[0]))


def test_thumb_side_switch_turns_only_the_grasp_frames(planner: Planner, cloud):
    kw = dict(camera_pose=cloud.camera_pose, min_score=0.0, **FAST)
    on = _until(planner, cloud.points, "candidates", **kw).candidates
    off = _until(planner, cloud.points, "candidates", thumb_side=False, **kw).candidates
    for f in ("score", "seed", "angle_index", "depth_index", "type_index", "translation"):
        np.testing.assert_array_equal(getattr(on, f), getattr(off, f))
    same = np.all(np.isclose(on.rotation, off.rotation, atol=1e-6), axis=(1, 2))
    twin = np.all(np.isclose(on.rotation, off.rotation @ np.diag([1, -1, -1]), atol=1e-6),
                  axis=(1, 2))  # fmt: skip
    assert (same | twin).all() and twin.any()


def test_check_switches_remove_their_counts_and_their_effect(planner: Planner, cloud):
    kw = dict(camera_pose=cloud.camera_pose, top_k=100, max_candidates=200, **FAST)
    on = planner.plan(cloud.points, **kw)
    assert {"unseen_space_removed", "second_pass_candidates"} <= set(on.counts)
    for switch, key in (("unseen_check", "unseen_space_removed"),
                        ("contact_check", "contact_check_removed"),
                        ("second_pass", "second_pass_candidates")):  # fmt: skip
        off = planner.plan(cloud.points, **{switch: False}, **kw)
        assert key not in off.counts, switch
    no_second = planner.plan(cloud.points, second_pass=False, **kw)
    assert no_second.num_candidates == no_second.counts["candidates"] < on.num_candidates
    # explore uses no term at all, whatever the switches say
    ex = planner.plan(cloud.points, mode="explore", **kw)
    assert not {"unseen_space_removed", "second_pass_candidates", "cut_removed_seeds",
                "floor_removed_seeds"} & set(ex.counts)  # fmt: skip


# ------------------------------------------------------------------------- options
def test_request_schema_and_cli_flags_come_from_the_one_declaration():
    declared = PlanOptions.model_fields
    public = set(declared) - LIBRARY_ONLY
    request = schemas.PlanOptionsIn.model_fields
    assert set(request) == public | set(DEPRECATED)
    for name in public:
        a, b = declared[name], request[name]
        assert (a.default, a.description, a.metadata) == (b.default, b.description, b.metadata)
    plan = build_parser()._subparsers._group_actions[0].choices["plan"]
    dests: dict = {}
    for action in plan._actions:  # the first flag of each option (not its legacy alias)
        dests.setdefault(action.dest, action)
    assert public <= set(dests) and not LIBRARY_ONLY & set(dests)
    for name in public:
        if name not in ("hand", "camera_pose", "workspace"):  # help of their file syntax
            assert declared[name].description.replace("%", "%%") in dests[name].help
    args = plan.parse_args(["c.npy", "--no-collision", "--geometry", "--top-k", "4",
                            "--no-second-pass", "--frame", "camera"])  # fmt: skip
    from multigrasp.cli_options import model_kwargs

    assert model_kwargs(args, args.plan_fields) == {
        "collision_check": False, "include_geometry": True, "top_k": 4, "second_pass": False,
        "frame": "camera"}  # fmt: skip
    train = build_parser()._subparsers._group_actions[0].choices["train"]
    tdests: dict = {}
    for action in train._actions:
        tdests.setdefault(action.dest, action)
    assert set(TrainConfig.model_fields) <= set(tdests)
    for name, f in TrainConfig.model_fields.items():
        assert f.description in tdests[name].help
    targs = train.parse_args(["--trials", "t.db", "--out", "o", "--batch", "64", "--no-progress"])
    assert model_kwargs(targs, targs.train_fields) == {"batch_size": 64, "progress": False}


def test_library_options_are_validated_by_name(planner: Planner, cloud):
    with pytest.raises(InvalidParameterError, match="top_k"):
        planner.plan(cloud.points, top_k=1000)
    with pytest.raises(InvalidParameterError, match="no_such_option"):
        planner.plan(cloud.points, no_such_option=1)
    with pytest.raises(InvalidParameterError, match="camera_pose"):
        planner.plan(cloud.points, frame="world")


def test_a_deprecated_field_is_accepted_ignored_and_noted(planner: Planner, cloud, monkeypatch):
    monkeypatch.setitem(DEPRECATED, "old_knob", "the planner no longer uses it")
    res = planner.plan(cloud.points, old_knob=3, top_k=2, **FAST)
    body = plan_response(res)
    assert [d["code"] for d in body["diagnostics"]][:1] == ["deprecated_option"]
    assert "old_knob" in body["diagnostics"][0]["message"]


# ------------------------------------------------------------------------- API: strict, 422s
@pytest.fixture(scope="module")
def client(tmp_path_factory):
    settings = Settings(data_dir=tmp_path_factory.mktemp("data"), pool_size=1, queue_size=4,
                        max_body_bytes=8 * 2**20, max_points=200_000)  # fmt: skip
    with TestClient(create_app(settings)) as c:
        yield c


def _b64(a) -> str:
    return base64.b64encode(np.ascontiguousarray(a, "<f4").tobytes()).decode()


def test_requests_are_strict_and_world_needs_a_pose(client, cloud):
    pts = {"points_b64": _b64(cloud.points[::20])}
    for bad in ({"collision_check": "true"}, {"top_k": "3"}, {"frame": "world"},
                {"frame": "robot"}):  # fmt: skip
        r = client.post("/v1/grasps", json={"cloud": pts, **bad})
        assert r.status_code == 422, bad
        assert r.headers["content-type"].startswith("application/problem+json")
    r = client.post("/v1/grasps", json={"cloud": pts, "frame": "world"})
    assert "camera_pose" in r.json()["detail"]


def test_a_centimetre_cloud_is_a_422_that_says_so(client, planner, cloud):
    cm = cloud.points[::4] * 100.0  # all within the validator's 100 (m) bound
    assert np.abs(cm).max() < 100
    with pytest.raises(CloudUnitsError):
        planner.plan(cm, seed=0)
    r = client.post("/v1/grasps", json={"cloud": {"points_b64": _b64(cm)}, "top_k": 1})
    assert r.status_code == 422 and r.json()["code"] == "cloud_units"
    assert "centimetres" in r.json()["detail"]
    mm = client.post("/v1/grasps", json={"cloud": {"points_b64": _b64(cm * 10)}, "top_k": 1})
    assert mm.status_code == 422 and mm.json()["code"] == "cloud_units"


# ------------------------------------------------------------------------- diagnostics
def _codes(body) -> list[str]:
    return [d["code"] for d in body["diagnostics"]]


def test_an_empty_table_says_why(planner: Planner):
    u, v = np.meshgrid(np.linspace(-0.3, 0.3, 200), np.linspace(-0.3, 0.3, 200))
    table = np.stack([u.ravel(), v.ravel(), np.full(u.size, 0.6)], 1).astype(np.float32)
    body = plan_response(planner.plan(table, seed=0))
    assert body["grasps"] == [] and _codes(body)[0] == "no_grasp"
    d = {x["code"]: x for x in body["diagnostics"]}
    assert d["points_kept"]["count"] == len(table)
    assert d["support_plane"]["count"] > 0 and "found" in d["support_plane"]["message"]
    assert d["seeds"]["count"] == 0 and "no object surface" in d["no_grasp"]["message"]


def test_a_cut_that_refuses_everything_says_so(planner: Planner, cloud):
    res = planner.plan(cloud.points, camera_pose=cloud.camera_pose, min_score=1.0, **FAST)
    body = plan_response(res)
    assert body["grasps"] == []
    d = {x["code"]: x for x in body["diagnostics"]}
    assert "confidence cut" in d["no_grasp"]["message"]
    # seeds the cut rules out before the representation (pruning) or after the ranking
    removed = sum(d[k]["count"] for k in ("cut_pruned_seeds", "cut_removed_seeds") if k in d)
    assert removed > 0 and d["candidates"]["count"] == 0
    assert all(isinstance(x["message"], str) and x["message"] for x in body["diagnostics"])
    schemas.PlanResponse.model_validate(body)


def test_a_world_frame_cloud_without_a_pose_gets_a_hint(planner: Planner, cloud):
    T = cloud.camera_pose
    world = (cloud.points @ T[:3, :3].T + T[:3, 3]).astype(np.float32)
    body = plan_response(planner.plan(world, **FAST))
    assert "plane_at_origin" in _codes(body)
    ok = plan_response(planner.plan(cloud.points, camera_pose=T, top_k=2, **FAST))
    assert ok["grasps"] and ok["diagnostics"] == []


# ------------------------------------------------------------------------- frames, widths
def _matrix(pose) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = pose["rotation"], pose["position"]
    return T


def test_world_frame_poses_are_camera_pose_times_camera_poses(planner: Planner, cloud):
    T = cloud.camera_pose
    kw = dict(camera_pose=T, top_k=5, include_geometry=True, **FAST)
    cam = plan_response(planner.plan(cloud.points, **kw), include_geometry=True)
    world = plan_response(planner.plan(cloud.points, frame="world", **kw), include_geometry=True)
    assert (cam["frame"], world["frame"]) == ("camera", "world") and len(cam["grasps"]) >= 3
    for gc, gw in zip(cam["grasps"], world["grasps"], strict=True):
        assert gc["score"] == gw["score"] and gc["width"] == gw["width"]
        for key in ("grasp_pose", "hand_pose", "pregrasp_hand_pose"):
            assert (gc[key]["frame"], gw[key]["frame"]) == ("camera", "world")
            np.testing.assert_allclose(_matrix(gw[key]), T @ _matrix(gc[key]), atol=2e-5)
        a = np.asarray(gc["geometry"][0]["a"])
        np.testing.assert_allclose(gw["geometry"][0]["a"], T[:3, :3] @ a + T[:3, 3], atol=2e-5)


def test_width_is_the_contact_width_and_opening_width_the_symmetric_opening(planner: Planner):
    """A 4 × 8 × 6 cm box on the table: grasps closing along its 4 cm side have contacts 4 cm
    apart (``width``); ``opening_width`` clears both contacts around the grasp point, so it is
    never less than the contact width, and the pre-shape opens to it."""
    box = trimesh.creation.box(extents=(0.04, 0.08, 0.06))
    box.apply_translation(-box.center_mass)
    pose = np.eye(4)
    pose[:3, 3] = (0.0, 0.0, 0.03)
    camera = DepthCamera(pose=_camera_pose(np.random.default_rng(0), (0.6, 0.6), 0.1), **SIM_STREAM)
    scene = Scene([SimObject(box, "box", "household", 0.2, 0.8, [box])], [pose], make_table(),
                  camera, 0)  # fmt: skip
    cloud = scene.render(np.random.default_rng(0))
    res = planner.plan(cloud.points, camera_pose=cloud.camera_pose, frame="world", seed=0,
                       top_k=60, min_score=0.0, collision_check=False)  # fmt: skip
    body = plan_response(res)
    width = np.array([g["width"] for g in body["grasps"]])
    opening = np.array([g["opening_width"] for g in body["grasps"]])
    assert len(width) >= 10 and (width <= opening).all() and (width > 0).all()
    np.testing.assert_allclose(opening, res.grasps.width, atol=1e-6)  # today's quantity
    closing = np.array([np.asarray(g["grasp_pose"]["rotation"])[:, 1] for g in body["grasps"]])
    across_x = np.abs(closing[:, 0]) > 0.97  # closing along the box's 4 cm side (world x)
    assert across_x.sum() >= 2
    np.testing.assert_allclose(width[across_x], 0.04, atol=0.006)
    assert (opening[across_x] - width[across_x] >= 0.002).all()  # margin + any off-centring


def test_fallback_grasps_come_from_below_the_cut_in_their_own_list(planner: Planner, cloud):
    """``fallback: N`` adds up to N collision-free grasps the cut dropped, never in ``grasps``,
    each marked ``below_cut``; without it the list is empty and the answer is unchanged."""
    kw = dict(camera_pose=cloud.camera_pose, **FAST)
    refused = plan_response(planner.plan(cloud.points, min_score=1.0, fallback=3, **kw))
    assert refused["grasps"] == [] and 1 <= len(refused["fallback_grasps"]) <= 3
    assert all(g["below_cut"] and g["score"] < 1.0 for g in refused["fallback_grasps"])
    assert all(g["collision_free"] for g in refused["fallback_grasps"])
    scores = [g["score"] for g in refused["fallback_grasps"]]
    assert scores == sorted(scores, reverse=True)
    assert "fallback_grasps" in {d["code"] for d in refused["diagnostics"]}
    schemas.PlanResponse.model_validate(refused)
    plain = plan_response(planner.plan(cloud.points, top_k=3, **kw))
    asked = plan_response(planner.plan(cloud.points, top_k=3, fallback=2, **kw))
    assert plain["fallback_grasps"] == []
    assert [g["hand_pose"] for g in asked["grasps"]] == [g["hand_pose"] for g in plain["grasps"]]
    cut = asked["grasps"][-1]["score"] if asked["grasps"] else 1.0
    assert all(g["score"] < 0.5 for g in asked["fallback_grasps"])  # the default cut, 0.5
    assert cut >= 0.5
