"""The track routes (service.tracks) and the SDK's Track, sync and async, on a live server."""

from __future__ import annotations

import asyncio
import base64

import numpy as np
import pytest
from fastapi.testclient import TestClient
from live import live_service

from multigrasp.client import ApiError, AsyncGraspClient, GraspClient, Track, TrackUpdate
from multigrasp.service.app import create_app
from multigrasp.service.settings import Settings
from multigrasp.service.tracks import TrackTable
from tests.test_tracker import CAMERA, motion, render


def _b64(points: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(points, "<f4").tobytes()).decode()


@pytest.fixture(scope="module")
def frames() -> list[np.ndarray]:
    return [render(motion(i), i) for i in range(3)]


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    settings = Settings(
        data_dir=tmp_path_factory.mktemp("data"), max_tracks=2, preload_hands=["inspire"]
    )
    with TestClient(create_app(settings)) as client:
        yield client


def test_track_lifecycle_and_errors(api, frames):
    pose = CAMERA.pose.tolist()
    r = api.post(
        "/v1/tracks",
        json={"cloud": {"points_b64": _b64(frames[0])}, "camera_pose": pose, "frame": "world"},
    )
    assert r.status_code == 201, r.text
    body = r.json()
    tid, grasp = body["track_id"], body["grasp"]
    assert set(grasp) >= {"grasp_pose", "hand_pose", "pregrasp_hand_pose", "posture", "rank"}
    # world frame: the grasp on the box top (z ≈ 6 cm above the table)
    assert abs(grasp["grasp_pose"]["position"][2] - 0.06) < 0.015
    up = api.post(
        f"/v1/tracks/{tid}", json={"cloud": {"points_b64": _b64(frames[1])}, "camera_pose": pose}
    )
    assert up.status_code == 200, up.text
    out = up.json()
    assert set(out) == {"grasp", "similarity", "lost", "motion"}
    assert not out["lost"] and 0.0 <= out["similarity"] <= 1.0
    M = np.asarray(out["motion"])
    assert M.shape == (4, 4) and np.linalg.norm(M[:3, 3]) < 0.02
    moved = np.subtract(out["grasp"]["grasp_pose"]["position"], grasp["grasp_pose"]["position"])
    assert np.linalg.norm(moved - [0.004, 0.002, 0.0]) < 0.005  # one frame of the box's slide

    # bad input: 422 in the problem shape, never a 500
    bad = api.post(f"/v1/tracks/{tid}", json={"cloud": {"points": [[0, 0, 1]] * 3}})
    assert bad.status_code == 422 and bad.json()["code"] == "invalid_cloud"
    bad = api.post(f"/v1/tracks/{tid}", json={"cloud": {"points_b64": "AAAA"}, "extra": 1})
    assert bad.status_code == 422 and bad.headers["content-type"].startswith("application/problem")
    bad = api.post("/v1/tracks", json={"cloud": {"points_b64": _b64(frames[0])}, "frame": "world"})
    assert bad.status_code == 422 and "camera_pose" in bad.json()["detail"]
    bad = api.post(f"/v1/tracks/{tid}", content=b"x", headers={"content-type": "text/plain"})
    assert bad.status_code == 415

    # a full table: 503 with Retry-After; the failed starts above took no place
    second = api.post("/v1/tracks", json={"cloud": {"points_b64": _b64(frames[0])}})
    assert second.status_code == 201
    full = api.post("/v1/tracks", json={"cloud": {"points_b64": _b64(frames[0])}})
    assert full.status_code == 503 and full.json()["code"] == "too_many_tracks"
    assert int(full.headers["retry-after"]) >= 1
    assert api.delete(f"/v1/tracks/{second.json()['track_id']}").status_code == 204

    # delete, then 404 for it (problem+json) and for an id that never was
    assert api.delete(f"/v1/tracks/{tid}").status_code == 204
    for method, path in (("post", f"/v1/tracks/{tid}"), ("delete", f"/v1/tracks/{tid}")):
        r = getattr(api, method)(path, **({"json": {"cloud": {"points_b64": _b64(frames[1])}}}
                                          if method == "post" else {}))  # fmt: skip
        assert r.status_code == 404 and r.json()["code"] == "unknown_track"


def test_tracks_expire():
    now = [0.0]
    table = TrackTable(tracker=None, ttl_s=5.0, max_tracks=1, clock=lambda: now[0])
    table.reserve()
    key = table.add(object(), "camera")
    assert table.get(key) is not None and len(table) == 1
    with pytest.raises(Exception) as full:
        table.reserve()
    assert full.value.status == 503 and full.value.headers["Retry-After"] == "5"
    now[0] = 4.0
    table.get(key)  # a request keeps it alive
    now[0] = 8.5
    assert len(table) == 1
    now[0] = 9.5
    with pytest.raises(Exception) as gone:
        table.get(key)
    assert gone.value.status == 404
    table.reserve()  # its place is free again


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    settings = Settings(data_dir=tmp_path_factory.mktemp("live"), preload_hands=["inspire"])
    with live_service(settings) as url:
        yield url


def test_sdk_track_sync(server, frames):
    with GraspClient(server) as client:
        with client.track(frames[0], camera_pose=CAMERA.pose) as track:
            assert isinstance(track, Track) and track.grasp.hand == "inspire"
            first = np.asarray(track.grasp.grasp_pose.position)
            up = track.update(frames[1], camera_pose=CAMERA.pose)
            assert isinstance(up, TrackUpdate) and not up.lost
            assert up.motion_matrix().shape == (4, 4)
            # camera frame: the box's 4.5 mm slide seen from the camera
            step = np.linalg.norm(np.asarray(up.grasp.grasp_pose.position) - first)
            assert 0.001 < step < 0.01
            tid = track.id
        assert track.closed
        with pytest.raises(ApiError) as gone:
            client._send(client._builder.track_update(tid, frames[2]))
        assert gone.value.status == 404 and gone.value.code == "unknown_track"


def test_sdk_track_async(server, frames):
    async def run():
        async with AsyncGraspClient(server) as client:
            # without a camera pose the world is the camera frame; the box top's centre
            top = (np.linalg.inv(CAMERA.pose) @ [0.0, 0.0, 0.06, 1.0])[:3]
            track = await client.track(frames[0], target=top)
            assert np.linalg.norm(np.asarray(track.grasp.grasp_pose.position) - top) < 0.04
            async with track:
                up = await track.update(frames[1])
                assert not up.lost and track.grasp is up.grasp
            assert track.closed
            await track.close()  # again: nothing to do

    asyncio.run(run())
