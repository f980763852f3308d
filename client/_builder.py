"""The request builder both clients share: what to send, how to read the answer, when to retry.

Nothing here does I/O; :class:`GraspClient` and :class:`AsyncGraspClient` only differ in how
they send a :class:`RequestSpec` and how they sleep between retries.
"""

from __future__ import annotations

import random
import uuid
from dataclasses import dataclass, field
from typing import Any

import httpx
import numpy as np
import orjson
import pybase64

from .errors import ApiError
from .types import Grasp

DEFAULT_TIMEOUT = httpx.Timeout(60.0, connect=5.0)


@dataclass(frozen=True)
class RequestSpec:
    """One HTTP request: method, path and an optional JSON body."""

    method: str
    path: str
    json: dict[str, Any] | None = None


@dataclass(frozen=True)
class RetryPolicy:
    """Retries on 429/503 (honouring ``Retry-After``) and on transport errors.

    ``retries`` extra attempts; the n-th waits ``backoff_s · 2^n`` (jittered ±25 %, at most
    ``max_backoff_s``) unless the server's ``Retry-After`` asks for longer. A read timeout is
    not retried: the server is working on the request, sending it again only adds load.
    """

    retries: int = 3
    backoff_s: float = 0.25
    max_backoff_s: float = 5.0
    statuses: frozenset[int] = field(default_factory=lambda: frozenset({429, 503}))

    def delay(self, attempt: int, retry_after: str | None = None) -> float:
        """Seconds to wait before attempt ``attempt + 1`` (attempt counts from 0)."""
        wait = min(self.max_backoff_s, self.backoff_s * 2**attempt)
        wait *= random.uniform(0.75, 1.25)
        if retry_after is not None:
            try:
                wait = max(wait, min(float(retry_after), self.max_backoff_s))
            except ValueError:
                pass
        return wait

    def retry_status(self, response: httpx.Response, attempt: int) -> bool:
        return response.status_code in self.statuses and attempt < self.retries

    def retry_exception(self, exc: httpx.TransportError, attempt: int) -> bool:
        return attempt < self.retries and not isinstance(exc, httpx.ReadTimeout)


def encode_points(points, what: str = "points") -> str:
    """Base64 of an (N,3) array as little-endian float32 (what ``cloud.points_b64`` takes)."""
    arr = np.asarray(points)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{what} must have shape (N, 3); got {arr.shape}")
    return pybase64.b64encode(np.ascontiguousarray(arr, "<f4").tobytes()).decode("ascii")


def _listify(value):
    return np.asarray(value, np.float64).tolist() if isinstance(value, np.ndarray) else value


class RequestBuilder:
    """Builds the requests of the API (docs/design.md §9) and decodes its answers."""

    def __init__(self, base_url: str, token: str | None = None, user_agent: str | None = None):
        self.base_url = base_url.rstrip("/")
        self.headers = {"Accept": "application/json, application/problem+json"}
        self.headers["User-Agent"] = user_agent or "multigrasp-client/0.1"
        if token:
            self.headers["Authorization"] = f"Bearer {token}"

    def plan(
        self,
        points,
        colors=None,
        *,
        hand: str | dict = "inspire",
        top_k: int = 10,
        **options: Any,
    ) -> RequestSpec:
        """``POST /v1/grasps``: points (N,3) m, colors (N,3) in [0,1]; options as the API's
        (max_candidates, collision_check, grasp_types, mode, augment, include_geometry, seed,
        camera_pose (4,4), workspace {"min", "max"} or a (min, max) pair, frame ("camera" or
        "world", which needs camera_pose), num_seeds, approach_distance, min_antipodal,
        centroid_scale, antipodal_scale, min_score, thumb_side, unseen_check, contact_check,
        second_pass); None means the server's default."""
        cloud: dict[str, Any] = {"points_b64": encode_points(points)}
        if colors is not None:
            cloud["colors_b64"] = encode_points(colors, "colors")
        body: dict[str, Any] = {"cloud": cloud, "hand": hand, "top_k": top_k}
        for name, value in options.items():
            if value is None:
                continue
            if name == "workspace" and not isinstance(value, dict):
                lo, hi = value
                value = {"min": _listify(np.asarray(lo)), "max": _listify(np.asarray(hi))}
            body[name] = _listify(value)
        return RequestSpec("POST", "/v1/grasps", body)

    def record_trial(
        self,
        grasp: Grasp,
        success: bool,
        *,
        source: str = "real",
        metadata: dict[str, Any] | None = None,
        trial_id: str | None = None,
        hand: str | None = None,
    ) -> RequestSpec:
        """``POST /v1/trials`` for a grasp returned by ``plan``. A fresh ``trial_id`` is chosen
        here when none is given, so the client's own retries never store the trial twice."""
        body = {
            "trial_id": trial_id or uuid.uuid4().hex,
            "hand": hand or grasp.hand,
            "representation": grasp.representation,
            "angle_index": grasp.angle_index,
            "depth_index": grasp.depth_index,
            "grasp_type_index": grasp.grasp_type_index,
            "success": bool(success),
            "source": source,
            "metadata": metadata or {},
        }
        if grasp.request_id:
            body["request_id"] = grasp.request_id
        return RequestSpec("POST", "/v1/trials", body)

    def track(
        self,
        points,
        *,
        hand: str | dict = "inspire",
        camera_pose=None,
        workspace=None,
        target=None,
        frame: str | None = None,
    ) -> RequestSpec:
        """``POST /v1/tracks``: points (N,3) m (camera frame) of the first frame; camera_pose
        (4,4) camera→world; workspace {"min", "max"} or a (min, max) pair; target (3,) a point
        to grasp near (in ``frame``); frame "camera" (default) or "world"."""
        body: dict[str, Any] = {"cloud": {"points_b64": encode_points(points)}, "hand": hand}
        if camera_pose is not None:
            body["camera_pose"] = _listify(np.asarray(camera_pose, np.float64))
        if workspace is not None:
            if not isinstance(workspace, dict):
                lo, hi = workspace
                workspace = {"min": _listify(np.asarray(lo)), "max": _listify(np.asarray(hi))}
            body["workspace"] = workspace
        if target is not None:
            body["target"] = {"point": _listify(np.asarray(target, np.float64).reshape(3))}
        if frame is not None:
            body["frame"] = frame
        return RequestSpec("POST", "/v1/tracks", body)

    def track_update(self, track_id: str, points, camera_pose=None) -> RequestSpec:
        """``POST /v1/tracks/{id}``: the next frame's points (N,3) m and, with a moving
        camera, its pose (4,4)."""
        body: dict[str, Any] = {"cloud": {"points_b64": encode_points(points)}}
        if camera_pose is not None:
            body["camera_pose"] = _listify(np.asarray(camera_pose, np.float64))
        return RequestSpec("POST", f"/v1/tracks/{track_id}", body)

    def track_close(self, track_id: str) -> RequestSpec:
        """``DELETE /v1/tracks/{id}``."""
        return RequestSpec("DELETE", f"/v1/tracks/{track_id}")

    def get(self, path: str) -> RequestSpec:
        return RequestSpec("GET", path)

    def kwargs(self, spec: RequestSpec) -> dict[str, Any]:
        """Keyword arguments of ``httpx.Client.request`` for a spec."""
        out: dict[str, Any] = {"method": spec.method, "url": spec.path}
        if spec.json is not None:
            # orjson: the standard encoder scans a 1.2 MB base64 string for escapes (~5 ms of
            # a 100k-point request); it writes NaN as null, which the server refuses (422).
            out["content"] = orjson.dumps(spec.json, option=orjson.OPT_SERIALIZE_NUMPY)
            out["headers"] = {"Content-Type": "application/json"}
        return out

    @staticmethod
    def decode(response: httpx.Response) -> Any:
        """The JSON body of a 2xx answer (None for 204), or ApiError from its problem+json."""
        if response.is_success:
            return None if response.status_code == 204 else response.json()
        try:
            body = response.json()
        except ValueError:
            body = None
        if not isinstance(body, dict):
            text = response.text[:500]
            raise ApiError(response.status_code, f"http_{response.status_code}", text, {})
        return_code = str(body.get("code", f"http_{response.status_code}"))
        detail = body.get("detail", "")
        if not isinstance(detail, str):
            detail = str(detail)
        raise ApiError(response.status_code, return_code, detail, body)
