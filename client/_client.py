"""``GraspClient`` and ``AsyncGraspClient``: twin httpx clients over one RequestBuilder."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import httpx

from ._builder import DEFAULT_TIMEOUT, RequestBuilder, RequestSpec, RetryPolicy
from .errors import TimeoutError, TransportError
from .types import Grasp, GraspSet, HandSummary, TrackUpdate, TrialReceipt

DEFAULT_URL = "http://127.0.0.1:8080"


def _transport_error(exc: httpx.TransportError) -> TransportError:
    if isinstance(exc, httpx.TimeoutException):
        return TimeoutError(f"request timed out: {exc!r}")
    return TransportError(f"no answer from the service: {exc!r}")


def _track_grasp(body: dict[str, Any], hand: str) -> Grasp:
    return Grasp.model_validate({**body, "hand": hand})


class Track:
    """A grasp tracked by the service (``GraspClient.track``); a context manager that
    deletes the track on exit.

    Attributes: ``id``; ``grasp``, the tracked grasp (the first frame's, then each update's);
    ``last``, the last :class:`TrackUpdate` (None before the first).
    """

    def __init__(self, client: GraspClient, body: dict[str, Any], hand: str):
        self._client = client
        self.id: str = body["track_id"]
        self.hand = hand
        self.grasp = _track_grasp(body["grasp"], hand)
        self.last: TrackUpdate | None = None
        self.closed = False

    def update(self, points, camera_pose=None) -> TrackUpdate:
        """Follow the grasp into the next frame: points (N,3) m in its camera frame, and with
        a moving camera its pose (4,4) camera→world."""
        spec = self._client._builder.track_update(self.id, points, camera_pose)
        body = self._client._send(spec)
        body["grasp"] = {**body["grasp"], "hand": self.hand}
        self.last = TrackUpdate.model_validate(body)
        self.grasp = self.last.grasp
        return self.last

    def close(self) -> None:
        """Delete the track on the service (again: a no-op)."""
        if not self.closed:
            self.closed = True
            self._client._send(self._client._builder.track_close(self.id))

    def __enter__(self) -> Track:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class AsyncTrack:
    """The asyncio twin of :class:`Track` (``AsyncGraspClient.track``); ``async with``."""

    def __init__(self, client: AsyncGraspClient, body: dict[str, Any], hand: str):
        self._client = client
        self.id: str = body["track_id"]
        self.hand = hand
        self.grasp = _track_grasp(body["grasp"], hand)
        self.last: TrackUpdate | None = None
        self.closed = False

    async def update(self, points, camera_pose=None) -> TrackUpdate:
        spec = self._client._builder.track_update(self.id, points, camera_pose)
        body = await self._client._send(spec)
        body["grasp"] = {**body["grasp"], "hand": self.hand}
        self.last = TrackUpdate.model_validate(body)
        self.grasp = self.last.grasp
        return self.last

    async def close(self) -> None:
        if not self.closed:
            self.closed = True
            await self._client._send(self._client._builder.track_close(self.id))

    async def __aenter__(self) -> AsyncTrack:
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()


class GraspClient:
    """Blocking client of the multigrasp service.

    >>> with GraspClient("http://127.0.0.1:8080") as client:   # doctest: +SKIP
    ...     grasps = client.plan(points, top_k=5)               # points (N,3) m, camera frame
    ...     client.record_trial(grasps[0], success=True)

    timeout: seconds or an ``httpx.Timeout``; retry: a :class:`RetryPolicy`; token: the
    server's ``MULTIGRASP_API_TOKEN``; transport: e.g. ``httpx.MockTransport`` for tests.
    """

    def __init__(
        self,
        base_url: str = DEFAULT_URL,
        *,
        token: str | None = None,
        timeout: float | httpx.Timeout = DEFAULT_TIMEOUT,
        retry: RetryPolicy | None = None,
        transport: httpx.BaseTransport | None = None,
    ):
        self._builder = RequestBuilder(base_url, token)
        self.retry = retry or RetryPolicy()
        self._http = httpx.Client(
            base_url=self._builder.base_url,
            headers=self._builder.headers,
            timeout=timeout,
            transport=transport,
        )

    def _send(self, spec: RequestSpec) -> Any:
        attempt = 0
        while True:
            try:
                response = self._http.request(**self._builder.kwargs(spec))
            except httpx.TransportError as exc:
                if not self.retry.retry_exception(exc, attempt):
                    raise _transport_error(exc) from exc
                time.sleep(self.retry.delay(attempt))
            else:
                if not self.retry.retry_status(response, attempt):
                    return self._builder.decode(response)
                time.sleep(self.retry.delay(attempt, response.headers.get("Retry-After")))
            attempt += 1

    def plan(
        self, points, colors=None, *, hand: str | dict = "inspire", top_k: int = 10, **options
    ) -> GraspSet:
        """Ranked grasps for one cloud: points (N,3) m in the camera frame; see
        :meth:`RequestBuilder.plan` for the options."""
        spec = self._builder.plan(points, colors, hand=hand, top_k=top_k, **options)
        return GraspSet.from_response(self._send(spec))

    def plan_raw(self, points, colors=None, **options) -> dict[str, Any]:
        """The response body of ``POST /v1/grasps`` as a dict."""
        return self._send(self._builder.plan(points, colors, **options))

    def record_trial(self, grasp: Grasp, success: bool, **kwargs) -> TrialReceipt:
        """Store an executed grasp's outcome (source, metadata, trial_id optional)."""
        return TrialReceipt.model_validate(
            self._send(self._builder.record_trial(grasp, success, **kwargs))
        )

    def track(self, points, *, hand: str | dict = "inspire", **options) -> Track:
        """Start tracking the best grasp of a first frame (points (N,3) m, camera frame);
        options camera_pose, workspace, target, frame as :meth:`RequestBuilder.track`."""
        body = self._send(self._builder.track(points, hand=hand, **options))
        return Track(self, body, hand if isinstance(hand, str) else str(hand.get("name", "")))

    def hands(self) -> list[HandSummary]:
        return [HandSummary.model_validate(h) for h in self._send(self._builder.get("/v1/hands"))]

    def hand(self, name: str) -> dict[str, Any]:
        """One hand's details, including its full profile."""
        return self._send(self._builder.get(f"/v1/hands/{name}"))

    def models(self) -> dict[str, Any]:
        return self._send(self._builder.get("/v1/models"))

    def health(self) -> dict[str, Any]:
        return self._send(self._builder.get("/healthz"))

    def ready(self) -> dict[str, Any]:
        return self._send(self._builder.get("/readyz"))

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> GraspClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class AsyncGraspClient:
    """The asyncio twin of :class:`GraspClient` (same arguments, awaitable methods)."""

    def __init__(
        self,
        base_url: str = DEFAULT_URL,
        *,
        token: str | None = None,
        timeout: float | httpx.Timeout = DEFAULT_TIMEOUT,
        retry: RetryPolicy | None = None,
        transport: httpx.AsyncBaseTransport | None = None,
    ):
        self._builder = RequestBuilder(base_url, token)
        self.retry = retry or RetryPolicy()
        self._http = httpx.AsyncClient(
            base_url=self._builder.base_url,
            headers=self._builder.headers,
            timeout=timeout,
            transport=transport,
        )

    async def _send(self, spec: RequestSpec) -> Any:
        attempt = 0
        while True:
            try:
                response = await self._http.request(**self._builder.kwargs(spec))
            except httpx.TransportError as exc:
                if not self.retry.retry_exception(exc, attempt):
                    raise _transport_error(exc) from exc
                await asyncio.sleep(self.retry.delay(attempt))
            else:
                if not self.retry.retry_status(response, attempt):
                    return self._builder.decode(response)
                await asyncio.sleep(self.retry.delay(attempt, response.headers.get("Retry-After")))
            attempt += 1

    async def plan(
        self, points, colors=None, *, hand: str | dict = "inspire", top_k: int = 10, **options
    ) -> GraspSet:
        spec = self._builder.plan(points, colors, hand=hand, top_k=top_k, **options)
        return GraspSet.from_response(await self._send(spec))

    async def plan_raw(self, points, colors=None, **options) -> dict[str, Any]:
        return await self._send(self._builder.plan(points, colors, **options))

    async def record_trial(self, grasp: Grasp, success: bool, **kwargs) -> TrialReceipt:
        body = await self._send(self._builder.record_trial(grasp, success, **kwargs))
        return TrialReceipt.model_validate(body)

    async def track(self, points, *, hand: str | dict = "inspire", **options) -> AsyncTrack:
        body = await self._send(self._builder.track(points, hand=hand, **options))
        return AsyncTrack(self, body, hand if isinstance(hand, str) else str(hand.get("name", "")))

    async def hands(self) -> list[HandSummary]:
        body = await self._send(self._builder.get("/v1/hands"))
        return [HandSummary.model_validate(h) for h in body]

    async def hand(self, name: str) -> dict[str, Any]:
        return await self._send(self._builder.get(f"/v1/hands/{name}"))

    async def models(self) -> dict[str, Any]:
        return await self._send(self._builder.get("/v1/models"))

    async def health(self) -> dict[str, Any]:
        return await self._send(self._builder.get("/healthz"))

    async def ready(self) -> dict[str, Any]:
        return await self._send(self._builder.get("/readyz"))

    async def aclose(self) -> None:
        await self._http.aclose()

    async def __aenter__(self) -> AsyncGraspClient:
        return self

    async def __aexit__(self, *exc) -> None:
        await self.aclose()
