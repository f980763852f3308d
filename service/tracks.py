"""Track routes (docs/design.md §14): ``POST /v1/tracks``, ``POST /v1/tracks/{id}``,
``DELETE /v1/tracks/{id}``, over :mod:`multigrasp.planning.tracker`.

Tracks live in this process's :class:`TrackTable`: bounded (``MULTIGRASP_MAX_TRACKS``; a full
table answers 503 with ``Retry-After``), expiring after ``MULTIGRASP_TRACK_TTL_S`` idle seconds
(then 404, like an unknown id). With several worker processes a track exists only in the one
that created it: run one worker, or route by track id (sticky sessions), see docs/dynamic.md.
Starting a track plans, so it and every update run on the planner pool like a plan.
"""

from __future__ import annotations

import math
import threading
import time
import uuid
from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Depends, Request
from fastapi.responses import JSONResponse, Response

from multigrasp.errors import InvalidParameterError, MultigraspError
from multigrasp.service import schemas
from multigrasp.service.app import (
    PROBLEM_JSON,
    ServiceDep,
    ServiceError,
    _is_json,
    _media_type,
    decode_cloud,
    get_service,
    parse_json,
    read_body,
    require_token,
    resolve_hand,
    validate_model,
)
from multigrasp.service.pool import PoolFullError


@dataclass
class _Entry:
    track: Any  # multigrasp.planning.tracker.Track
    frame: str  # "camera" | "world": of every pose returned
    used: float  # monotonic seconds of the last request
    lock: threading.Lock = field(default_factory=threading.Lock)


class TrackTable:
    """The tracks of one process: at most ``max_tracks``, each expiring ``ttl_s`` seconds
    after its last request. Thread-safe; one track's updates run one at a time."""

    def __init__(self, tracker, ttl_s: float, max_tracks: int, clock=time.monotonic):
        self.tracker = tracker
        self.ttl_s = float(ttl_s)
        self.max_tracks = int(max_tracks)
        self._clock = clock
        self._lock = threading.Lock()
        self._tracks: dict[str, _Entry] = {}
        self._reserved = 0

    def __len__(self) -> int:
        with self._lock:
            self._sweep()
            return len(self._tracks)

    def _sweep(self) -> None:
        now = self._clock()
        for key in [k for k, e in self._tracks.items() if now - e.used > self.ttl_s]:
            del self._tracks[key]

    def reserve(self) -> None:
        """Hold a place for a track being started, or raise the 503 of a full table."""
        with self._lock:
            self._sweep()
            if len(self._tracks) + self._reserved >= self.max_tracks:
                now = self._clock()
                oldest = min((e.used for e in self._tracks.values()), default=now)
                wait = max(1, math.ceil(self.ttl_s - (now - oldest)))
                raise ServiceError(
                    503,
                    "too_many_tracks",
                    f"all {self.max_tracks} tracks are in use; delete one, or retry when the "
                    f"idlest expires (after {self.ttl_s:g} s idle)",
                    {"Retry-After": str(wait)},
                )
            self._reserved += 1

    def release(self) -> None:
        with self._lock:
            self._reserved -= 1

    def add(self, track, frame: str) -> str:
        """Store a started track in its reserved place; returns its id."""
        key = uuid.uuid4().hex
        with self._lock:
            self._reserved -= 1
            self._tracks[key] = _Entry(track, frame, self._clock())
        return key

    def get(self, key: str) -> _Entry:
        with self._lock:
            self._sweep()
            entry = self._tracks.get(key)
            if entry is None:
                raise ServiceError(404, "unknown_track", f"no track {key!r} (unknown or expired)")
            entry.used = self._clock()
            return entry

    def touch(self, entry: _Entry) -> None:
        with self._lock:
            entry.used = self._clock()

    def remove(self, key: str) -> None:
        with self._lock:
            self._sweep()
            if self._tracks.pop(key, None) is None:
                raise ServiceError(404, "unknown_track", f"no track {key!r} (unknown or expired)")


_TABLE_LOCK = threading.Lock()


def get_tracks(request: Request, service: ServiceDep) -> TrackTable:
    """The app's track table, made on first use over the service's planner."""
    table = getattr(request.app.state, "tracks", None)
    if table is None or table.tracker.planner is not service.planner:
        with _TABLE_LOCK:
            table = getattr(request.app.state, "tracks", None)
            if table is None or table.tracker.planner is not service.planner:
                from multigrasp.planning.tracker import Tracker

                s = service.settings
                table = TrackTable(Tracker(service.planner), s.track_ttl_s, s.max_tracks)
                request.app.state.tracks = table
    return table


TracksDep = Annotated[TrackTable, Depends(get_tracks)]


def _grasp_body(entry: _Entry, collision_free: bool) -> dict:
    """The tracked grasp now, as a plan's grasp, in the track's frame."""
    from multigrasp.planning.response import grasp_dict

    track = entry.track
    frame_pose = track.camera_pose if entry.frame == "camera" else np.eye(4)
    g = track.grasps_in(track.pose, frame_pose)
    g.collision_free[:] = collision_free
    return grasp_dict(track.hand, g, 0, frame=entry.frame)


def _json_body(request: Request, body: bytes, model):
    media = _media_type(request)
    if not _is_json(media):
        raise ServiceError(
            415, "unsupported_media_type", f"content type {media or '(none)'!r}; use JSON"
        )
    return validate_model(model, parse_json(body))


async def _on_pool(service, fn, *args):
    try:
        return await service.pool.run(fn, *args)
    except PoolFullError as exc:
        service.metrics.rejected.inc()
        raise ServiceError(
            503, "overloaded", str(exc), {"Retry-After": str(service.settings.retry_after_s)}
        ) from None


def _internal(exc: Exception) -> ServiceError:
    import logging

    logging.getLogger("multigrasp.service").exception("tracker failed")
    return ServiceError(500, "internal_error", "the tracker failed; the error is logged")


def _start_job(service, table: TrackTable, req: schemas.TrackCreate) -> dict:
    points, _ = decode_cloud(req.cloud, service.settings.max_points)
    if req.frame == "world" and req.camera_pose is None:
        raise InvalidParameterError("frame 'world' needs camera_pose")
    target = None
    if req.target is not None:
        target = np.asarray(req.target.point, np.float64)
        if req.frame == "world":  # the tracker takes the target in the camera frame
            inv = np.linalg.inv(np.asarray(req.camera_pose, np.float64))
            target = inv[:3, :3] @ target + inv[:3, 3]
    try:
        track = table.tracker.start(
            points,
            hand=resolve_hand(req.hand, service.hands),
            camera_pose=req.camera_pose,
            workspace=None if req.workspace is None else req.workspace.model_dump(),
            target=target,
        )
    except MultigraspError:
        raise
    except Exception as exc:
        raise _internal(exc) from None
    entry = _Entry(track, req.frame, 0.0)
    body = {"grasp": _grasp_body(entry, bool(track.grasp.collision_free[0]))}
    body["track_id"] = table.add(track, req.frame)
    return body


def _update_job(service, table: TrackTable, entry: _Entry, req: schemas.TrackUpdateIn) -> dict:
    points, _ = decode_cloud(req.cloud, service.settings.max_points)
    with entry.lock:  # one track's frames in order, one at a time
        try:
            update = table.tracker.update(entry.track, points, camera_pose=req.camera_pose)
        except MultigraspError:
            raise
        except Exception as exc:
            raise _internal(exc) from None
        table.touch(entry)
        # later frames are not collision-checked (only the first frame's plan is)
        grasp = _grasp_body(entry, False)
    return {
        "grasp": grasp,
        "similarity": round(update.similarity, 6),
        "lost": update.lost,
        "motion": np.round(update.motion, 7).tolist(),
    }


def _problems(*codes: int) -> dict:
    from http import HTTPStatus

    ref = {"$ref": "#/components/schemas/Problem"}
    return {
        c: {"description": HTTPStatus(c).phrase, "content": {PROBLEM_JSON: {"schema": ref}}}
        for c in codes
    }


def _body_of(name: str) -> dict:
    schema = {"$ref": f"#/components/schemas/{name}"}
    return {"requestBody": {"required": True, "content": {"application/json": {"schema": schema}}}}


def build_tracks_router() -> APIRouter:
    """The track routes (authenticated like every v1 route)."""
    router = APIRouter(
        prefix="/v1/tracks",
        tags=["tracking"],
        dependencies=[Depends(require_token), Depends(get_service)],
    )

    @router.post(
        "",
        status_code=201,
        response_model=schemas.TrackCreated,
        responses=_problems(400, 401, 404, 413, 415, 422, 503),
        openapi_extra=_body_of("TrackCreate"),
        operation_id="create_track",
    )
    async def create_track(request: Request, service: ServiceDep, table: TracksDep):
        """Plan on the first frame and track its best grasp (or the one nearest
        ``target.point``); the grasp comes back in ``frame`` (camera unless ``world``)."""
        body = await read_body(request, service.settings.max_body_bytes)
        req = _json_body(request, body, schemas.TrackCreate)
        table.reserve()
        try:
            out = await _on_pool(service, _start_job, service, table, req)
        except BaseException:
            table.release()
            raise
        return JSONResponse(out, status_code=201)

    @router.post(
        "/{track_id}",
        response_model=schemas.TrackUpdateOut,
        responses=_problems(400, 401, 404, 413, 415, 422, 503),
        openapi_extra=_body_of("TrackUpdateIn"),
        operation_id="update_track",
    )
    async def update_track(
        track_id: str, request: Request, service: ServiceDep, table: TracksDep
    ) -> JSONResponse:
        """Follow the track into the next frame: ``{grasp, similarity, lost, motion}``. With
        a moving camera send every frame's ``camera_pose``."""
        body = await read_body(request, service.settings.max_body_bytes)
        req = _json_body(request, body, schemas.TrackUpdateIn)
        entry = table.get(track_id)
        return JSONResponse(await _on_pool(service, _update_job, service, table, entry, req))

    @router.delete(
        "/{track_id}",
        status_code=204,
        response_class=Response,
        responses=_problems(401, 404),
        operation_id="delete_track",
    )
    def delete_track(track_id: str, table: TracksDep) -> Response:
        """Forget a track (its place in the table is free at once)."""
        table.remove(track_id)
        return Response(status_code=204)

    return router


__all__ = ["TrackTable", "build_tracks_router", "get_tracks"]
