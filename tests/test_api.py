"""The HTTP service in-process (TestClient): routes agree, bad input gets problem+json 4xx."""

from __future__ import annotations

import base64
import io
import json
import pickle
import threading
import time
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
import yaml
from fastapi.testclient import TestClient

from multigrasp.cli import main as cli_main
from multigrasp.cli import openapi_yaml
from multigrasp.service import schemas
from multigrasp.service.app import create_app
from multigrasp.service.settings import Settings
from multigrasp.sim.scenes import make_scene

ROOT = Path(__file__).resolve().parent.parent
FAST = {"top_k": 3, "max_candidates": 300, "num_seeds": 64}
PROBLEM_KEYS = {"type", "title", "status", "detail", "code"}


@pytest.fixture(scope="module")
def cloud() -> np.ndarray:
    """(20000,3) float32, a cluttered table seen by the overhead camera."""
    pts = make_scene(2, num_objects=3).render(np.random.default_rng(2)).points
    return pts[np.random.default_rng(0).choice(len(pts), 20_000, replace=False)]


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    settings = Settings(
        data_dir=tmp_path_factory.mktemp("data"),
        pool_size=2,
        queue_size=4,
        max_body_bytes=4 * 2**20,
        max_points=60_000,
    )
    with TestClient(create_app(settings)) as c:
        yield c


def b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, "<f4").tobytes()).decode()


def npy_bytes(a) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=True)
    return buf.getvalue()


def o3d_bytes(points: np.ndarray, suffix: str, tmp_path: Path) -> bytes:
    path = tmp_path / f"cloud{suffix}"
    pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.ascontiguousarray(points, np.float32)))
    o3d.t.io.write_point_cloud(str(path), pcd)
    return path.read_bytes()


def comparable(body: dict) -> dict:
    return {k: v for k, v in body.items() if k not in ("request_id", "timing_ms")}


def assert_problem(r, status: int | tuple, code: str | None = None) -> dict:
    statuses = status if isinstance(status, tuple) else (status,)
    assert r.status_code in statuses, (r.status_code, r.text[:300])
    assert r.headers["content-type"].startswith("application/problem+json"), r.headers
    body = r.json()
    assert set(body) == PROBLEM_KEYS
    assert body["status"] == r.status_code
    if code is not None:
        assert body["code"] == code, body
    return body


# ------------------------------------------------------------------------------ good requests
def test_every_route_gives_the_same_grasps(client, cloud, tmp_path):
    params = {**FAST, "workspace": {"min": [-1, -1, 0.1], "max": [1, 1, 2]}}
    ref = client.post("/v1/grasps", json={"cloud": {"points_b64": b64(cloud)}, **params})
    assert ref.status_code == 200, ref.text
    assert ref.headers["content-type"] == "application/json"
    ref = comparable(ref.json())
    assert ref["grasps"], "the test scene should have graspable objects"
    others = [
        client.post("/v1/grasps", json={"cloud": {"points": cloud.tolist()}, **params}),
        client.post("/grasps", json={"cloud": {"points_b64": b64(cloud)}, **params}),
    ]
    for suffix in (".npy", ".ply", ".pcd"):
        data = npy_bytes(cloud) if suffix == ".npy" else o3d_bytes(cloud, suffix, tmp_path)
        others.append(
            client.post(
                "/v1/grasps",
                files={"cloud": (f"scan{suffix}", data, "application/octet-stream")},
                data={"params": json.dumps(params)},
            )
        )
    for r in others:
        assert r.status_code == 200, r.text
        assert comparable(r.json()) == ref


def test_response_is_the_cli_json(client, cloud, tmp_path, capsys):
    path = tmp_path / "cloud.npy"
    np.save(path, cloud)
    argv = ["plan", str(path), "--json", "--top-k", "3", "--max-candidates", "300"]
    assert cli_main(argv) == 0
    cli = json.loads(capsys.readouterr().out)
    r = client.post(
        "/v1/grasps", json={"cloud": {"points_b64": b64(cloud)}, "top_k": 3, "max_candidates": 300}
    )
    assert r.status_code == 200
    assert comparable(r.json()) == comparable(cli)


def test_ranking_options_reach_the_planner(client, cloud):
    """min_antipodal, centroid_scale and antipodal_scale are request options: the floor holds
    for every grasp, and the antipodal weight lowers the scores of cells below its scale."""
    body = {"cloud": {"points_b64": b64(cloud)}, **FAST, "top_k": 20, "seed": 0}
    r = client.post("/v1/grasps", json={**body, "min_antipodal": 0.6, "centroid_scale": 0.0})
    assert r.status_code == 200
    grasps = r.json()["grasps"]
    assert grasps and all(g["antipodal_score"] >= 0.6 for g in grasps)
    low = client.post("/v1/grasps", json={**body, "min_antipodal": 0.0}).json()["grasps"]
    assert min(g["antipodal_score"] for g in low) < 0.6  # without the floor: lower ones too
    tau = sorted(g["score"] for g in low)[len(low) // 2]
    sure = client.post("/v1/grasps", json={**body, "min_antipodal": 0.0, "min_score": tau})
    assert sure.status_code == 200
    assert 0 < len(sure.json()["grasps"]) < len(low)
    assert all(g["score"] >= tau for g in sure.json()["grasps"])
    flat = {**body, "min_antipodal": 0.0, "min_score": 0.0}
    full = client.post("/v1/grasps", json={**flat, "antipodal_scale": 0.0}).json()["grasps"]
    weighed = client.post("/v1/grasps", json={**flat, "antipodal_scale": 1.0}).json()["grasps"]
    assert full and weighed  # at scale 1 the weight is s itself, and p and the lever are <= 1
    assert all(g["score"] <= g["antipodal_score"] + 1e-6 for g in weighed)
    assert any(g["score"] > g["antipodal_score"] for g in full)


def test_response_matches_the_schema(client, cloud):
    r = client.post(
        "/v1/grasps",
        json={"cloud": {"points_b64": b64(cloud)}, **FAST, "include_geometry": True},
    )
    body = r.json()
    schemas.PlanResponse.model_validate(body)
    assert set(body) == set(schemas.PlanResponse.model_fields)
    for g in body["grasps"]:
        assert set(g) == set(schemas.GraspOut.model_fields)
        rep = np.asarray(g["representation"])
        assert rep.shape == (12, 5, 2)


def test_inline_profile_plans(client, cloud):
    profile = client.get("/v1/hands/parallel_jaw").json()["profile"]
    r = client.post(
        "/v1/grasps",
        json={"cloud": {"points_b64": b64(cloud)}, **FAST, "hand": profile},
    )
    assert r.status_code == 200, r.text
    assert r.json()["hand"] == "parallel_jaw"


def test_hands_models_probes(client):
    hands = client.get("/v1/hands").json()
    assert {h["name"] for h in hands} >= {"inspire", "parallel_jaw"}
    inspire = client.get("/v1/hands/inspire").json()
    assert inspire["num_grasp_types"] == len(inspire["grasp_types"]) == 16
    assert inspire["actuators"][:2] == ["little", "ring"]
    models = client.get("/v1/models").json()
    assert models["representation"]["num_angles"] == 12
    assert len(models["representation"]["depths"]) == 5
    assert client.get("/healthz").json()["status"] == "ok"
    ready = client.get("/readyz").json()
    assert ready["ready"] and ready["pool_size"] == 2


def test_metrics(client, cloud):
    client.post("/v1/grasps", json={"cloud": {"points_b64": b64(cloud)}, **FAST})
    text = client.get("/metrics").text
    assert 'multigrasp_planner_stage_seconds_bucket{le="0.001",stage="representation"}' in text
    assert "multigrasp_pool_queue_depth" in text
    assert 'route="/v1/grasps",status="200"' in text


def test_openapi_is_up_to_date():
    """Regenerate with `multigrasp openapi` when this fails."""
    committed = yaml.safe_load((ROOT / "openapi.yaml").read_text())
    assert committed == yaml.safe_load(openapi_yaml())
    comps = committed["components"]["schemas"]
    assert comps["PlanRequest"]["examples"] and comps["TrialIn"]["examples"]
    paths = committed["paths"]
    for p in ("/v1/grasps", "/grasps", "/v1/trials", "/v1/hands", "/v1/hands/{name}"):
        assert p in paths
    assert {"/v1/models", "/healthz", "/readyz", "/metrics"} <= set(paths)


# ------------------------------------------------------------------------------- bad requests
def _rep() -> list:
    return np.full((12, 5, 2), 0.5).tolist()


def _trial(**kw) -> dict:
    base = {
        "hand": "inspire",
        "representation": _rep(),
        "angle_index": 1,
        "depth_index": 1,
        "grasp_type_index": 1,
        "success": True,
    }
    return {**base, **kw}


def _ply_truncated() -> bytes:
    pts = np.random.default_rng(0).uniform(0, 1, (500, 3)).astype("<f4")
    head = (
        "ply\nformat binary_little_endian 1.0\nelement vertex 500\n"
        "property float x\nproperty float y\nproperty float z\nend_header\n"
    )
    return head.encode() + pts.tobytes()[: 500 * 12 // 2]


POINT = [0.0, 0.0, 0.5]
GOOD_CLOUD = {
    "points": [[0.01 * i, 0.01 * j, 0.5 + 0.002 * (i % 3)] for i in range(20) for j in range(20)]
}
JSON = "application/json"


def _multi(name: str, data: bytes, params: str | None = None):
    return {"files": {"cloud": (name, data, "application/octet-stream")}, "params": params}


# (id, method, path, how: json / raw (bytes, content type) / multipart, expected status, code)
BAD = [
    ("bad-json", "/v1/grasps", ("raw", b'{"cloud": ', JSON), 400, "invalid_json"),
    ("not-json-at-all", "/v1/grasps", ("raw", b"\xff\xfe garbage", JSON), 400, "invalid_json"),
    (
        "nan-literal",
        "/v1/grasps",
        ("raw", b'{"cloud": {"points": [[NaN, 0, 0]]}}', JSON),
        400,
        None,
    ),
    (
        "inf-literal",
        "/v1/grasps",
        ("raw", b'{"cloud": {"points": [[Infinity,0,0]]}}', JSON),
        400,
        None,
    ),
    (
        "nan-in-option",
        "/v1/grasps",
        ("raw", b'{"cloud": {"points": [[0,0,0]]}, "approach_distance": NaN}', JSON),
        400,
        None,
    ),
    ("body-not-object", "/v1/grasps", ("json", [1, 2, 3]), 422, "validation_error"),
    ("missing-cloud", "/v1/grasps", ("json", {"top_k": 3}), 422, "validation_error"),
    (
        "both-point-forms",
        "/v1/grasps",
        ("json", {"cloud": {"points": [POINT], "points_b64": ""}}),
        422,
        None,
    ),
    ("no-point-form", "/v1/grasps", ("json", {"cloud": {}}), 422, None),
    ("points-wrong-width", "/v1/grasps", ("json", {"cloud": {"points": [[0, 0]] * 20}}), 422, None),
    (
        "points-not-numbers",
        "/v1/grasps",
        ("json", {"cloud": {"points": [["a", 0, 0]] * 20}}),
        422,
        None,
    ),
    ("points-flat", "/v1/grasps", ("json", {"cloud": {"points": [0.0] * 60}}), 422, None),
    ("empty-cloud", "/v1/grasps", ("json", {"cloud": {"points": []}}), 422, "invalid_cloud"),
    ("one-point", "/v1/grasps", ("json", {"cloud": {"points": [POINT]}}), 422, "invalid_cloud"),
    (
        "b64-not-base64",
        "/v1/grasps",
        ("json", {"cloud": {"points_b64": "@@@not base64@@@"}}),
        422,
        "invalid_cloud",
    ),
    (
        "b64-wrong-length",
        "/v1/grasps",
        ("json", {"cloud": {"points_b64": base64.b64encode(b"x" * 100).decode()}}),
        422,
        "invalid_cloud",
    ),
    (
        "b64-nan",
        "/v1/grasps",
        ("json", {"cloud": {"points_b64": b64(np.full((20, 3), np.nan))}}),
        422,
        "invalid_cloud",
    ),
    (
        "b64-inf",
        "/v1/grasps",
        ("json", {"cloud": {"points_b64": b64(np.full((20, 3), np.inf))}}),
        422,
        "invalid_cloud",
    ),
    (
        "colors-mismatch",
        "/v1/grasps",
        ("json", {"cloud": {**GOOD_CLOUD, "colors": [[0, 0, 0]]}}),
        422,
        "invalid_cloud",
    ),
    (
        "huge-top-k",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "top_k": 10**9}),
        422,
        "validation_error",
    ),
    ("zero-top-k", "/v1/grasps", ("json", {"cloud": GOOD_CLOUD, "top_k": 0}), 422, None),
    ("negative-seed", "/v1/grasps", ("json", {"cloud": GOOD_CLOUD, "seed": -1}), 422, None),
    ("bad-mode", "/v1/grasps", ("json", {"cloud": GOOD_CLOUD, "mode": "yolo"}), 422, None),
    ("floor>1", "/v1/grasps", ("json", {"cloud": GOOD_CLOUD, "min_antipodal": 1.5}), 422, None),
    ("lever<0", "/v1/grasps", ("json", {"cloud": GOOD_CLOUD, "centroid_scale": -0.1}), 422, None),
    ("weight>1", "/v1/grasps", ("json", {"cloud": GOOD_CLOUD, "antipodal_scale": 2}), 422, None),
    ("min-score>1", "/v1/grasps", ("json", {"cloud": GOOD_CLOUD, "min_score": 1.1}), 422, None),
    ("unknown-field", "/v1/grasps", ("json", {"cloud": GOOD_CLOUD, "topk": 3}), 422, None),
    (
        "unknown-hand",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "hand": "robotiq"}),
        404,
        "unknown_hand",
    ),
    (
        "hand-as-path",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "hand": str(ROOT / "hands/inspire.yaml")}),
        404,
        "unknown_hand",
    ),
    (
        "unknown-grasp-type",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "grasp_types": ["karate_chop"]}),
        422,
        "unknown_grasp_type",
    ),
    (
        "grasp-type-index-out",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "grasp_types": [99]}),
        422,
        None,
    ),
    (
        "empty-grasp-types",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "grasp_types": []}),
        422,
        None,
    ),
    (
        "inline-profile-empty",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "hand": {}}),
        422,
        "invalid_profile",
    ),
    (
        "inline-profile-bad-field",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "hand": {"name": "x", "mass": -1}}),
        422,
        "invalid_profile",
    ),
    (
        "camera-pose-not-rigid",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "camera_pose": (np.eye(4) * 2).tolist()}),
        422,
        "invalid_parameter",
    ),
    (
        "camera-pose-3x3",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "camera_pose": np.eye(3).tolist()}),
        422,
        "validation_error",
    ),
    (
        "workspace-inverted",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "workspace": {"min": [1, 1, 1], "max": [0, 0, 0]}}),
        422,
        "invalid_parameter",
    ),
    (
        "workspace-2d",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "workspace": {"min": [0, 0], "max": [1, 1]}}),
        422,
        None,
    ),
    (
        "workspace-empty-crop",
        "/v1/grasps",
        ("json", {"cloud": GOOD_CLOUD, "workspace": {"min": [5, 5, 5], "max": [6, 6, 6]}}),
        422,
        None,
    ),
    (
        "coordinates-in-mm",
        "/v1/grasps",
        ("json", {"cloud": {"points": [[100.0 * i, 0, 500] for i in range(20)]}}),
        422,
        "cloud_units",
    ),
    (
        "too-many-points",
        "/v1/grasps",
        ("json", {"cloud": {"points_b64": b64(np.zeros((70_000, 3)))}}),
        413,
        "too_many_points",
    ),
    ("body-over-limit", "/v1/grasps", ("raw", b" " * (5 * 2**20), JSON), 413, "payload_too_large"),
    ("text-plain", "/v1/grasps", ("raw", b"hello", "text/plain"), 415, "unsupported_media_type"),
    ("no-content-type", "/v1/grasps", ("raw", b"{}", ""), 415, "unsupported_media_type"),
    (
        "octet-stream",
        "/v1/grasps",
        ("raw", npy_bytes(np.zeros((20, 3))), "application/octet-stream"),
        415,
        None,
    ),
    ("multipart-no-file", "/v1/grasps", ("multipart", None), 422, "validation_error"),
    (
        "npy-pickled",
        "/v1/grasps",
        ("multipart", _multi("c.npy", npy_bytes(np.array([{"a": 1}], dtype=object)))),
        422,
        "invalid_cloud",
    ),
    (
        "npy-raw-pickle",
        "/v1/grasps",
        ("multipart", _multi("c.npy", pickle.dumps([[0, 0, 0]] * 20))),
        422,
        "invalid_cloud",
    ),
    (
        "npy-wrong-shape",
        "/v1/grasps",
        ("multipart", _multi("c.npy", npy_bytes(np.zeros((20, 4), np.float32)))),
        422,
        "invalid_cloud",
    ),
    (
        "npy-strings",
        "/v1/grasps",
        ("multipart", _multi("c.npy", npy_bytes(np.array([["a", "b", "c"]] * 20)))),
        422,
        "invalid_cloud",
    ),
    (
        "ply-truncated",
        "/v1/grasps",
        ("multipart", _multi("c.ply", _ply_truncated())),
        422,
        "invalid_cloud",
    ),
    (
        "ply-garbage",
        "/v1/grasps",
        ("multipart", _multi("c.ply", b"not a ply at all")),
        422,
        "invalid_cloud",
    ),
    (
        "pcd-garbage",
        "/v1/grasps",
        ("multipart", _multi("c.pcd", b"# .PCD v0.7\nVERSION 0.7\n")),
        422,
        "invalid_cloud",
    ),
    (
        "unknown-suffix",
        "/v1/grasps",
        ("multipart", _multi("c.xyz", b"0 0 0\n")),
        422,
        "invalid_cloud",
    ),
    (
        "params-not-json",
        "/v1/grasps",
        ("multipart", _multi("c.npy", npy_bytes(np.zeros((20, 3))), "{top_k")),
        400,
        "invalid_json",
    ),
    (
        "params-bad-value",
        "/v1/grasps",
        ("multipart", _multi("c.npy", npy_bytes(np.zeros((20, 3))), '{"top_k": -4}')),
        422,
        "validation_error",
    ),
    ("get-grasps", "/v1/grasps", ("get",), 405, "method_not_allowed"),
    ("unknown-route", "/v2/grasps", ("json", {}), 404, "not_found"),
    ("unknown-hand-detail", "/v1/hands/robotiq", ("get",), 404, "unknown_hand"),
    ("trial-empty", "/v1/trials", ("json", {}), 422, "validation_error"),
    (
        "trial-wrong-shape",
        "/v1/trials",
        ("json", _trial(representation=[[[0.5, 0.5]]])),
        422,
        "invalid_trial",
    ),
    (
        "trial-ragged",
        "/v1/trials",
        ("json", _trial(representation=[[[0.5, 0.5]], [[0.5]]])),
        422,
        "invalid_trial",
    ),
    ("trial-angle-out", "/v1/trials", ("json", _trial(angle_index=12)), 422, "invalid_trial"),
    ("trial-depth-out", "/v1/trials", ("json", _trial(depth_index=5)), 422, "invalid_trial"),
    ("trial-type-out", "/v1/trials", ("json", _trial(grasp_type_index=16)), 422, "invalid_trial"),
    (
        "trial-negative-index",
        "/v1/trials",
        ("json", _trial(angle_index=-1)),
        422,
        "validation_error",
    ),
    ("trial-unknown-hand", "/v1/trials", ("json", _trial(hand="robotiq")), 404, "unknown_hand"),
    ("trial-bad-source", "/v1/trials", ("json", _trial(source="dream")), 422, "validation_error"),
    (
        "trial-success-not-bool",
        "/v1/trials",
        ("json", _trial(success="maybe")),
        422,
        "validation_error",
    ),
    ("trial-bad-id", "/v1/trials", ("json", _trial(trial_id="a b/c")), 422, "validation_error"),
    (
        "trial-nan-metadata",
        "/v1/trials",
        ("raw", json.dumps(_trial(metadata={"x": float("nan")})).encode(), JSON),
        400,
        "invalid_json",
    ),
    (
        "trial-form-encoded",
        "/v1/trials",
        ("raw", b"hand=inspire", "application/x-www-form-urlencoded"),
        415,
        None,
    ),
]


@pytest.mark.parametrize("path,how,status,code", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_request_gets_problem_json(client, path, how, status, code):
    kind = how[0]
    if kind == "json":
        r = client.post(path, json=how[1])
    elif kind == "raw":
        headers = {"content-type": how[2]} if how[2] else {}
        r = client.post(path, content=how[1], headers=headers)
    elif kind == "get":
        r = client.get(path)
    else:  # multipart
        spec = how[1] or {"files": {"other": ("x.txt", b"x", "text/plain")}, "params": None}
        data = {"params": spec["params"]} if spec["params"] is not None else None
        r = client.post(path, files=spec["files"], data=data)
    assert_problem(r, status, code)
    assert client.get("/healthz").status_code == 200


def test_still_answers_after_bad_requests(client, cloud):
    assert len(BAD) >= 30
    r = client.post("/v1/grasps", json={"cloud": {"points_b64": b64(cloud)}, **FAST})
    assert r.status_code == 200
    assert r.json()["grasps"]


# ----------------------------------------------------------------------------- auth, overload
def test_bearer_token(tmp_path, cloud):
    app = create_app(Settings(data_dir=tmp_path, api_token="s3cret"))
    with TestClient(app) as c:
        assert c.get("/healthz").status_code == 200
        assert c.get("/readyz").status_code == 200
        r = c.get("/v1/hands")
        assert_problem(r, 401, "unauthorized")
        assert r.headers["www-authenticate"] == "Bearer"
        assert_problem(c.get("/v1/hands", headers={"Authorization": "Bearer nope"}), 401)
        body = {"cloud": {"points_b64": b64(cloud)}, **FAST}
        assert_problem(c.post("/v1/grasps", json=body), 401)
        ok = {"Authorization": "Bearer s3cret"}
        assert c.get("/v1/hands", headers=ok).status_code == 200
        assert c.post("/v1/grasps", json=body, headers=ok).status_code == 200


class _SlowPlanner:
    """Delegates to the real planner after a pause, to hold the pool busy."""

    def __init__(self, planner, pause_s: float):
        self._planner, self._pause = planner, pause_s

    def __getattr__(self, name):
        return getattr(self._planner, name)

    def plan(self, *args, **kwargs):
        time.sleep(self._pause)
        return self._planner.plan(*args, **kwargs)


def test_full_pool_answers_503_with_retry_after(tmp_path):
    app = create_app(Settings(data_dir=tmp_path, pool_size=1, queue_size=1, retry_after_s=2))
    body = {"cloud": GOOD_CLOUD, "top_k": 1, "num_seeds": 16}
    with TestClient(app) as c:
        service = app.state.service
        service.planner = _SlowPlanner(service.planner, 0.6)
        results: list = []

        def post():
            results.append(c.post("/v1/grasps", json=body))

        threads = [threading.Thread(target=post) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        busy = [r for r in results if r.status_code == 503]
        assert busy, [r.status_code for r in results]
        for r in busy:
            assert_problem(r, 503, "overloaded")
            assert r.headers["retry-after"] == "2"
        assert all(r.status_code in (200, 503) for r in results)
        rejected = f"multigrasp_pool_rejected_total {float(len(busy))}"
        assert rejected in c.get("/metrics").text
