"""Operations (docs/design.md §15): request ids, JSON logs, offline docs, strict requests, the exact
security scheme, graceful shutdown of a real `multigrasp serve`."""

from __future__ import annotations

import base64
import json
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from multigrasp.service.app import create_app
from multigrasp.service.process import ServerProcess
from multigrasp.service.settings import Settings

SAMPLE = Path(__file__).parent / "data" / "sample_cloud.npy"
FAST = {"top_k": 3, "max_candidates": 300, "num_seeds": 64}


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    settings = Settings(data_dir=tmp_path_factory.mktemp("data"), preload_hands=["inspire"])
    with TestClient(create_app(settings)) as c:
        yield c


def _b64(points: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(points, "<f4").tobytes()).decode()


def test_request_id_is_echoed_honoured_and_in_the_plan(client):
    r = client.get("/healthz")
    rid = r.headers["x-request-id"]
    assert len(rid) == 32 and client.get("/healthz").headers["x-request-id"] != rid
    assert client.get("/healthz", headers={"X-Request-ID": "cell-3.req:42"}).headers[
        "x-request-id"
    ] == "cell-3.req:42"
    # An id that could forge log lines is replaced, not echoed.
    bad = client.get("/healthz", headers={"X-Request-ID": "a b\tc"}).headers["x-request-id"]
    assert bad != "a b\tc" and len(bad) == 32
    cloud = np.load(SAMPLE)
    r = client.post(
        "/v1/grasps",
        json={"cloud": {"points_b64": _b64(cloud)}, **FAST},
        headers={"X-Request-ID": "plan-0001"},
    )
    assert r.status_code == 200, r.text
    assert r.headers["x-request-id"] == "plan-0001" and r.json()["request_id"] == "plan-0001"
    # errors carry it too
    assert client.get("/v1/hands/nobody").headers["x-request-id"]


@pytest.mark.parametrize(
    "field,value",
    [("success", "yes"), ("success", 1), ("angle_index", "1"), ("angle_index", 1.5)],
)
def test_trial_fields_are_strict(client, field, value):
    body = {
        "hand": "inspire",
        "representation": [[[0.5, 0.5]] * 5] * 12,
        "angle_index": 1,
        "depth_index": 1,
        "grasp_type_index": 1,
        "success": True,
        field: value,
    }
    r = client.post("/v1/trials", json=body)
    assert r.status_code == 422, r.text
    assert r.json()["code"] == "validation_error" and field in r.json()["detail"]


@pytest.mark.parametrize("field,value", [("collision_check", "true"), ("top_k", "5")])
def test_plan_options_are_strict(client, field, value):
    cloud = {"points_b64": _b64(np.load(SAMPLE)[:100])}
    r = client.post("/v1/grasps", json={"cloud": cloud, field: value})
    assert r.status_code == 422 and field in r.json()["detail"]


def test_b64_the_schema_allows_is_what_the_service_accepts(client):
    """The documented pattern is exactly what decodes to N×3 float32."""
    import re

    doc = client.get("/openapi.json").json()
    prop = doc["components"]["schemas"]["CloudIn"]["properties"]["points_b64"]
    pattern = re.compile(prop["pattern"])
    good = _b64(np.load(SAMPLE)[:50])
    assert pattern.match(good) and len(good) >= prop["minLength"]
    for bad in (good + "A", good[:-1] + "=", good[:16 * 9]):
        ok = pattern.match(bad) and len(bad) >= prop["minLength"]
        r = client.post("/v1/grasps", json={"cloud": {"points_b64": bad}, **FAST})
        assert not ok and r.status_code == 422


def test_docs_are_served_offline(client):
    for page, asset in (("/docs", "swagger-ui-bundle.js"), ("/redoc", "redoc.standalone.js")):
        html = client.get(page).text
        assert asset in html
        assert "cdn" not in html.lower() and "fonts.googleapis" not in html
        urls = [u for u in html.split('"') if u.startswith("/static/")]
        assert urls, html
        for url in urls:
            r = client.get(url)
            assert r.status_code == 200 and len(r.content) > 100, url


def test_security_scheme_only_with_a_token(tmp_path):
    for token in (None, "s3cret"):
        app = create_app(Settings(data_dir=tmp_path, api_token=token))
        doc = app.openapi()
        schemes = doc.get("components", {}).get("securitySchemes", {})
        assert bool(schemes) == (token is not None)
        for path, item in doc["paths"].items():
            for op in item.values():
                open_route = path in ("/healthz", "/readyz")
                if token is None or open_route:
                    assert op["security"] == [] and "401" not in op["responses"], path
                else:
                    assert op["security"] == [{"HTTPBearer": []}] and "401" in op["responses"]
        assert "404" in doc["paths"]["/v1/trials/{trial_id}"]["get"]["responses"]


def test_graceful_shutdown_finishes_in_flight_plans_and_logs_json(tmp_path):
    """SIGTERM while a plan runs: the plan still gets its 200, the server exits 0 in < 10 s;
    every log line is one JSON object and the access record carries the request id."""
    env = {"MULTIGRASP_PRELOAD_HANDS": '["inspire"]', "MULTIGRASP_LOG_FORMAT": "json"}
    srv = ServerProcess(tmp_path / "data", env=env).start()
    cloud = np.load(SAMPLE)
    result = {}

    def plan():
        body = {"cloud": {"points_b64": _b64(cloud)}, "top_k": 5, "num_seeds": 2048}
        r = httpx.post(
            f"{srv.url}/v1/grasps", json=body, headers={"X-Request-ID": "drain-1"}, timeout=60
        )
        result["status"], result["grasps"] = r.status_code, len(r.json().get("grasps", []))

    t = threading.Thread(target=plan)
    t.start()
    time.sleep(0.5)  # the plan is running (it takes seconds at 2048 seeds)
    t0 = time.monotonic()
    code = srv.stop(timeout_s=10)
    took = time.monotonic() - t0
    t.join()
    assert result.get("status") == 200, (result, srv.log_tail())
    # uvicorn re-raises the SIGTERM once it has shut down cleanly, so the exit status says
    # "terminated by SIGTERM" (-15 here, 143 from a container); a SIGKILL after the timeout
    # would be -9.
    assert code in (0, -15) and took < 10
    assert "Application shutdown complete" in srv.log_tail(20000)
    records = [json.loads(line) for line in srv.log_path.read_text().splitlines() if line]
    assert {"time", "level", "logger", "message"} <= set(records[0])
    access = [r for r in records if r["logger"] == "multigrasp.access"]
    plan_rec = [r for r in access if r.get("request_id") == "drain-1"]
    assert plan_rec and plan_rec[0]["status"] == 200 and plan_rec[0]["path"] == "/v1/grasps"
