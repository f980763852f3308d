"""The SDK against a live server on a real socket, and with only httpx/numpy/pydantic."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import textwrap

import httpx
import numpy as np
import pytest
from live import free_port, live_service

from multigrasp.client import (
    ApiError,
    AsyncGraspClient,
    Grasp,
    GraspClient,
    GraspSet,
    RetryPolicy,
    TimeoutError,
    TransportError,
)
from multigrasp.service import schemas
from multigrasp.service.settings import Settings
from multigrasp.sim.scenes import make_scene

FAST = {"top_k": 4, "max_candidates": 300, "num_seeds": 64}
NO_RETRY = RetryPolicy(retries=0)



@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A uvicorn server in a thread on 127.0.0.1; yields its base URL."""
    settings = Settings(data_dir=tmp_path_factory.mktemp("data"), pool_size=2)
    with live_service(settings) as url:
        yield url


@pytest.fixture(scope="module")
def cloud() -> np.ndarray:
    pts = make_scene(2, num_objects=3).render(np.random.default_rng(2)).points
    return pts[np.random.default_rng(0).choice(len(pts), 20_000, replace=False)]


def test_plan_and_record_trial(server, cloud):
    with GraspClient(server) as client:
        assert client.health()["status"] == "ok"
        assert {h.name for h in client.hands()} >= {"inspire", "parallel_jaw"}
        grasps = client.plan(cloud, **FAST)
        assert isinstance(grasps, GraspSet) and 0 < len(grasps) <= 4
        assert grasps.hand == "inspire" and grasps.models["ranking"]
        g = next(iter(grasps))
        assert isinstance(g, Grasp) and g.hand == "inspire" and g.request_id
        assert grasps.rotation.shape == (len(grasps), 3, 3)
        assert grasps.representation.shape == (len(grasps), 12, 5, 2)
        receipt = client.record_trial(g, success=True, metadata={"object": "mug"}, trial_id="t-1")
        assert receipt.created and receipt.trial_id == "t-1" and receipt.count >= 1
        again = client.record_trial(g, success=True, metadata={"object": "mug"}, trial_id="t-1")
        assert not again.created and again.count == receipt.count
        fresh = client.record_trial(grasps[-1], success=False, source="sim")
        assert fresh.created and fresh.count == receipt.count + 1


def test_grasp_set_ops(server, cloud):
    with GraspClient(server) as client:
        grasps = client.plan(
            cloud, collision_check=False, top_k=8, max_candidates=300, num_seeds=64
        )
    assert len(grasps) > 1
    asc = grasps.sorted(descending=True)
    assert np.all(np.diff(asc.score) <= 0)
    by_width = grasps.sorted("width", descending=False)
    assert np.all(np.diff(by_width.width) >= 0)
    name = grasps[0].grasp_type
    only = grasps.filter_type(name)
    assert len(only) >= 1 and all(g.grasp_type == name for g in only)
    assert len(grasps.filter(grasp_types=[grasps[0].grasp_type_index])) == len(only)
    assert len(grasps.filter(min_score=2.0)) == 0
    assert len(grasps[:2]) == 2 and len(grasps[grasps.score > -1]) == len(grasps)
    arr = grasps.to_graspnet_array()
    assert arr.shape == (len(grasps), 17)
    g = grasps[0]
    np.testing.assert_allclose(arr[0, :4], [g.score, g.opening_width, 0.02, g.depth])
    assert g.width <= g.opening_width  # the contacts lie within the opening
    np.testing.assert_allclose(arr[0, 4:13], np.asarray(g.grasp_pose.rotation).reshape(9))
    np.testing.assert_allclose(arr[0, 13:16], g.grasp_pose.position)
    assert np.all(arr[:, 16] == -1)


def test_errors_are_typed(server, cloud):
    with GraspClient(server, retry=NO_RETRY) as client:
        with pytest.raises(ApiError) as e:
            client.plan(cloud, hand="robotiq", **FAST)
        assert e.value.status == 404 and e.value.code == "unknown_hand"
        with pytest.raises(ApiError) as e:
            client.plan(cloud[:1], **FAST)
        assert e.value.status == 422 and e.value.code == "invalid_cloud"
        with pytest.raises(ValueError):
            client.plan(cloud[:, :2])
    with GraspClient(f"http://127.0.0.1:{free_port()}", retry=RetryPolicy(1, 0.01)) as client:
        with pytest.raises(TransportError):
            client.health()


def test_async_client(server, cloud):
    async def go():
        async with AsyncGraspClient(server) as client:
            assert (await client.health())["status"] == "ok"
            sets = await asyncio.gather(*(client.plan(cloud, **FAST) for _ in range(3)))
            assert len({len(s) for s in sets}) == 1
            np.testing.assert_array_equal(sets[0].score, sets[2].score)
            r = await client.record_trial(sets[0][0], success=False)
            assert r.created

    asyncio.run(go())


def test_retries_on_503_then_succeeds():
    calls = []

    def handler(request: httpx.Request) -> httpx.Response:
        calls.append(request)
        if len(calls) < 3:
            return httpx.Response(
                503,
                headers={"Retry-After": "0", "content-type": "application/problem+json"},
                json={
                    "type": "x",
                    "title": "t",
                    "status": 503,
                    "detail": "busy",
                    "code": "overloaded",
                },
            )
        return httpx.Response(200, json={"status": "ok", "version": "0"})

    retry = RetryPolicy(retries=3, backoff_s=0.01)
    with GraspClient("http://x", retry=retry, transport=httpx.MockTransport(handler)) as c:
        assert c.health()["status"] == "ok"
    assert len(calls) == 3
    calls.clear()
    with GraspClient(
        "http://x", retry=RetryPolicy(1, 0.01), transport=httpx.MockTransport(handler)
    ) as c:
        with pytest.raises(ApiError) as e:
            c.health()
    assert e.value.status == 503 and e.value.code == "overloaded"


def test_timeout_is_typed():
    def handler(request: httpx.Request) -> httpx.Response:
        raise httpx.ReadTimeout("slow", request=request)

    with GraspClient("http://x", transport=httpx.MockTransport(handler)) as c:
        with pytest.raises(TimeoutError):
            c.health()


def test_client_grasp_model_matches_schema():
    assert set(schemas.GraspOut.model_fields) <= set(Grasp.model_fields)


_BLOCKED = textwrap.dedent(
    """
    import sys, importlib.abc
    BLOCK = {"torch", "open3d", "fastapi", "starlette", "uvicorn", "scipy", "trimesh", "fcl",
             "safetensors", "yaml", "prometheus_client", "multipart", "python_multipart"}
    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCK:
                raise ImportError(f"{name} is blocked in this test")
    sys.meta_path.insert(0, Block())
    import numpy as np
    from multigrasp.client import GraspClient
    pts = np.load(sys.argv[2])
    with GraspClient(sys.argv[1]) as c:
        grasps = c.plan(pts, top_k=2, max_candidates=300, num_seeds=64)
        print("grasps", len(grasps), grasps.to_graspnet_array().shape)
        print("trial", c.record_trial(grasps[0], success=True).created)
    bad = sorted(m for m in sys.modules if m.split(".")[0] in BLOCK)
    assert not bad, bad
    assert not any(m.startswith(("multigrasp.service", "multigrasp.planning")) for m in sys.modules)
    """
)


def test_client_needs_only_httpx_numpy_pydantic(server, cloud, tmp_path):
    path = tmp_path / "cloud.npy"
    np.save(path, cloud)
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    out = subprocess.run(
        [sys.executable, "-c", _BLOCKED, server, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "grasps" in out.stdout and "trial True" in out.stdout
