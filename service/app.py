"""The HTTP service of docs/design.md §9, built by :func:`create_app`.

The lifespan loads the planner, the shipped hands and their decision models once, opens the
trial store and starts the bounded planner pool; route functions reach them through
dependencies (``get_service``), never through module globals. Planning runs on the pool
(``MULTIGRASP_POOL_SIZE`` threads, ``MULTIGRASP_QUEUE_SIZE`` waiting; beyond that 503 +
``Retry-After``). Every error is ``application/problem+json`` ``{type, title, status, detail,
code}``; bad input never yields a 500.

Run it with ``multigrasp serve`` or ``uvicorn --factory multigrasp.service.app:create_app``.
"""

from __future__ import annotations

import binascii
import hmac
import json
import logging
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass
from http import HTTPStatus
from pathlib import Path as Path_
from typing import Annotated, Any

import numpy as np
import pybase64
from fastapi import APIRouter, Depends, FastAPI, Path, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.openapi.utils import get_openapi
from fastapi.responses import HTMLResponse, JSONResponse, Response
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from fastapi.staticfiles import StaticFiles
from prometheus_client import (
    CONTENT_TYPE_LATEST,
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    generate_latest,
)
from pydantic import BaseModel, ValidationError
from starlette.datastructures import UploadFile
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.formparsers import MultiPartException, MultiPartParser
from starlette.routing import Match

import multigrasp
from multigrasp.errors import (
    CloudUnitsError,
    InvalidCloudError,
    MultigraspError,
    ProfileError,
    UnknownHandError,
)
from multigrasp.hands import Hand, get_hand, shipped_profiles
from multigrasp.planning.planner import resolve_inline_hand
from multigrasp.service import schemas, viewer
from multigrasp.service.logs import RequestIdMiddleware, current_request_id
from multigrasp.service.pool import PoolFullError, WorkerPool
from multigrasp.service.settings import Settings
from multigrasp.trials import (
    SqlTrialStore,
    Trial,
    TrialConflictError,
    TrialStore,
    describe,
    open_store,
)

log = logging.getLogger("multigrasp.service")

PROBLEM_JSON = "application/problem+json"


# ------------------------------------------------------------------------------------- errors
class ServiceError(MultigraspError):
    """An HTTP-level error: carries its own status, code and extra response headers."""

    def __init__(self, status: int, code: str, detail: str, headers: dict[str, str] | None = None):
        super().__init__(detail)
        self.status = status
        self.code = code
        self.headers = headers or {}


def problem(
    status: int, code: str, detail: str, headers: dict[str, str] | None = None
) -> JSONResponse:
    """An ``application/problem+json`` response (RFC 9457) with the ``code`` extension."""
    body = {
        "type": f"urn:multigrasp:problem:{code}",
        "title": HTTPStatus(status).phrase,
        "status": status,
        "detail": detail,
        "code": code,
    }
    return JSONResponse(body, status_code=status, headers=headers, media_type=PROBLEM_JSON)


_STATUS_CODES = {
    400: "bad_request",
    401: "unauthorized",
    404: "not_found",
    405: "method_not_allowed",
    406: "not_acceptable",
    413: "payload_too_large",
    415: "unsupported_media_type",
}


def _validation_detail(errors: list[dict]) -> str:
    """'body.cloud.points.3: Tuple should have at most 3 items; ...' (at most 10 errors)."""
    parts = [
        f"{'.'.join(str(x) for x in e.get('loc', ())) or '<root>'}: {e.get('msg', 'invalid')}"
        for e in errors[:10]
    ]
    if len(errors) > 10:
        parts.append(f"... and {len(errors) - 10} more")
    return "; ".join(parts)


def _install_error_handlers(app: FastAPI) -> None:
    async def on_multigrasp(request: Request, exc: MultigraspError) -> JSONResponse:
        if exc.status >= 500 and exc.status != 503:
            log.error(
                "%s %s failed: %s (%s)", request.method, request.url.path, exc.detail, exc.code
            )
        return problem(exc.status, exc.code, exc.detail, getattr(exc, "headers", None))

    async def on_validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        return problem(422, "validation_error", _validation_detail(list(exc.errors())))

    async def on_http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        detail = exc.detail if isinstance(exc.detail, str) else HTTPStatus(exc.status_code).phrase
        if exc.status_code == 404 and detail == "Not Found":
            detail = f"no route {request.method} {request.url.path}"
        code = _STATUS_CODES.get(exc.status_code, f"http_{exc.status_code}")
        headers = getattr(exc, "headers", None)
        if exc.status_code == 405:  # Starlette names only the first route on the path
            headers = {**(headers or {}), "Allow": _allowed_methods(request)}
        return problem(exc.status_code, code, detail, headers)

    async def on_unexpected(request: Request, exc: Exception) -> JSONResponse:
        log.exception("unexpected error in %s %s", request.method, request.url.path)
        return problem(500, "internal_error", "internal error; it has been logged")

    app.add_exception_handler(MultigraspError, on_multigrasp)
    app.add_exception_handler(RequestValidationError, on_validation)
    app.add_exception_handler(StarletteHTTPException, on_http)
    app.add_exception_handler(Exception, on_unexpected)


def _allowed_methods(request: Request) -> str:
    """The ``Allow`` header of a 405: every method of every route on the request's path (a
    path served by several routes, e.g. POST and DELETE of one track, lists them all)."""
    scope = {**request.scope, "method": "__none__"}
    methods: set[str] = set()
    for route in request.app.router.routes:
        if route.matches(scope)[0] != Match.NONE:
            methods |= set(getattr(route, "methods", None) or ())
    return ", ".join(sorted(methods))


# ------------------------------------------------------------------------------------ metrics
class Metrics:
    """Prometheus metrics in a registry of their own (one per app)."""

    def __init__(self) -> None:
        r = self.registry = CollectorRegistry()
        self.requests = Counter(
            "multigrasp_http_requests_total",
            "HTTP requests by route template and status",
            ["method", "route", "status"],
            registry=r,
        )
        self.latency = Histogram(
            "multigrasp_http_request_duration_seconds",
            "HTTP request latency",
            ["method", "route"],
            buckets=(0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60),
            registry=r,
        )
        self.stage = Histogram(
            "multigrasp_planner_stage_seconds",
            "planner stage latency (timing_ms of each response)",
            ["stage"],
            buckets=(0.001, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30),
            registry=r,
        )
        self.queue_depth = Gauge(
            "multigrasp_pool_queue_depth", "plan requests waiting for a thread", registry=r
        )
        self.in_flight = Gauge(
            "multigrasp_pool_in_flight", "plan requests admitted (running + waiting)", registry=r
        )
        self.rejected = Counter(
            "multigrasp_pool_rejected_total", "plan requests refused with 503", registry=r
        )
        self.grasps = Histogram(
            "multigrasp_grasps_returned",
            "grasps per plan response",
            buckets=(0, 1, 2, 5, 10, 20, 50, 100),
            registry=r,
        )
        self.trials = Counter(
            "multigrasp_trials_total",
            "trials stored",
            ["hand", "source", "success"],
            registry=r,
        )

    def observe_plan(self, body: dict) -> None:
        for stage, ms in body["timing_ms"].items():
            self.stage.labels(stage).observe(ms / 1000.0)
        self.grasps.observe(len(body["grasps"]))


class _MetricsMiddleware:
    """Counts requests and times them by route template (unmatched paths share one label)."""

    def __init__(self, app, metrics: Metrics):
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        status = {"code": 500}

        async def send_status(message):
            if message["type"] == "http.response.start":
                status["code"] = message["status"]
            await send(message)

        t0 = time.perf_counter()
        try:
            await self.app(scope, receive, send_status)
        finally:
            route = scope.get("route")
            name = getattr(route, "path", "<unmatched>")
            method = scope.get("method", "")
            self.metrics.requests.labels(method, name, str(status["code"])).inc()
            self.metrics.latency.labels(method, name).observe(time.perf_counter() - t0)


# -------------------------------------------------------------------------------------- state
@dataclass
class Service:
    """What the lifespan loads once; route functions get it through ``get_service``."""

    settings: Settings
    planner: Any  # multigrasp.planning.planner.Planner (imported lazily: torch)
    hands: dict[str, Hand]
    store: TrialStore | SqlTrialStore
    pool: WorkerPool
    metrics: Metrics

    @property
    def num_angles(self) -> int:
        return int(self.planner.representation.num_angles)

    @property
    def depths(self) -> list[float]:
        return [float(d) for d in self.planner.representation.depths]


def _load_planner(settings: Settings) -> tuple[Any, dict[str, Hand]]:
    """The planner, the shipped hands and their decision models (slow: imports torch)."""
    from multigrasp.planning.planner import Planner

    planner = Planner()
    names = settings.preload_hands or shipped_profiles()
    hands = {}
    for name in names:
        hands[name] = get_hand(name)
        planner.decision_for(hands[name])
    return planner, hands


def get_service(request: Request) -> Service:
    service = getattr(request.app.state, "service", None)
    if service is None:
        raise ServiceError(503, "not_ready", "the service is starting or stopping")
    return service


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


ServiceDep = Annotated[Service, Depends(get_service)]
_bearer = HTTPBearer(auto_error=False, description="MULTIGRASP_API_TOKEN, when the server sets one")


def require_token(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """401 unless the request carries the configured bearer token (no-op when none is set)."""
    token = get_settings(request).api_token
    if token is None:
        return
    given = credentials.credentials if credentials is not None else ""
    if not hmac.compare_digest(given.encode(), token.get_secret_value().encode()):
        raise ServiceError(
            401,
            "unauthorized",
            "missing or wrong bearer token (Authorization: Bearer <MULTIGRASP_API_TOKEN>)",
            {"WWW-Authenticate": "Bearer"},
        )


# --------------------------------------------------------------------------------- body input
def _media_type(request: Request) -> str:
    return request.headers.get("content-type", "").split(";", 1)[0].strip().lower()


def _is_json(media_type: str) -> bool:
    return media_type == "application/json" or (
        media_type.startswith("application/") and media_type.endswith("+json")
    )


async def read_body(request: Request, limit: int) -> bytes:
    """The request body, or 413 as soon as it exceeds ``limit`` bytes."""
    length = request.headers.get("content-length")
    if length is not None and length.isdigit() and int(length) > limit:
        raise ServiceError(413, "payload_too_large", f"body of {length} bytes exceeds {limit}")
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise ServiceError(413, "payload_too_large", f"body exceeds {limit} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def parse_json(data: bytes | str, where: str = "body") -> Any:
    """Strict JSON: NaN, Infinity and -Infinity literals are refused (400 invalid_json)."""
    try:
        return json.loads(data, parse_constant=_reject_constant)
    except (ValueError, RecursionError) as exc:
        raise ServiceError(400, "invalid_json", f"{where} is not valid JSON: {exc}") from None


def validate_model(model: type[BaseModel], obj: Any, loc: tuple = ("body",)):
    """``model.model_validate(obj)``, errors as a RequestValidationError under ``loc``."""
    try:
        return model.model_validate(obj)
    except ValidationError as exc:
        errors = [
            {"loc": loc + tuple(e["loc"]), "msg": e["msg"], "type": e["type"]}
            for e in exc.errors(include_url=False)
        ]
        raise RequestValidationError(errors) from None


def _decode_b64(text: str, what: str) -> np.ndarray:
    """(N,3) float32 from base64 of little-endian float32."""
    try:
        # pybase64 (SIMD): the standard library decodes ~200 MB/s, 7 ms of a 100k-point cloud
        raw = pybase64.b64decode(text, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise InvalidCloudError(f"{what} is not valid base64: {exc}") from None
    if len(raw) % 12:
        raise InvalidCloudError(
            f"{what} decodes to {len(raw)} bytes, not a multiple of 12 (N×3 float32)"
        )
    out = np.frombuffer(raw, "<f4").reshape(-1, 3).astype(np.float32)
    # The JSON form's per-coordinate bounds, checked here for the binary form.
    if not np.isfinite(out).all():
        raise InvalidCloudError(f"{what} holds non-finite values")
    return out


def _check_points(n: int, max_points: int) -> None:
    if n > max_points:
        raise ServiceError(
            413, "too_many_points", f"cloud has {n} points; at most {max_points} are accepted"
        )


def decode_cloud(cloud: schemas.CloudIn, max_points: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Points (N,3) float32 m and colours (N,3) float32 or None, from a JSON cloud."""
    if cloud.points_b64 is not None:
        _check_points(len(cloud.points_b64) * 3 // 4 // 12, max_points)
        points = _decode_b64(cloud.points_b64, "cloud.points_b64")
    else:
        _check_points(len(cloud.points), max_points)
        points = np.asarray(cloud.points, np.float32).reshape(-1, 3)
    if np.abs(points).max(initial=0.0) > schemas.MAX_COORD_M:
        raise CloudUnitsError(
            f"cloud has coordinates beyond ±{schemas.MAX_COORD_M:g} m (a cloud in millimetres?); "
            "coordinates are metres"
        )
    colors = None
    if cloud.colors_b64 is not None:
        colors = _decode_b64(cloud.colors_b64, "cloud.colors_b64")
    elif cloud.colors is not None:
        colors = np.asarray(cloud.colors, np.float32).reshape(-1, 3)
    if colors is not None:
        if ((colors < 0) | (colors > 1)).any():
            raise InvalidCloudError("cloud colours must lie in [0, 1]")
        if len(colors) != len(points):
            raise InvalidCloudError(f"{len(colors)} colours for {len(points)} points")
        if not np.isfinite(colors).all():
            raise InvalidCloudError("cloud colours must be finite")
    return points, colors


async def _stream_of(data: bytes) -> AsyncIterator[bytes]:
    yield data


async def parse_multipart(
    request: Request, body: bytes, limit: int
) -> tuple[bytes, str, schemas.PlanOptionsIn]:
    """(file bytes, file suffix, options) of a multipart upload: file ``cloud``, JSON ``params``."""
    parser = MultiPartParser(
        request.headers, _stream_of(body), max_files=1, max_fields=1, max_part_size=limit
    )
    try:
        form = await parser.parse()
    except MultiPartException as exc:
        raise ServiceError(400, "invalid_multipart", f"malformed multipart body: {exc}") from None
    try:
        upload = form.get("cloud")
        if not isinstance(upload, UploadFile):
            raise RequestValidationError(
                [{"loc": ("body", "cloud"), "msg": "a file field 'cloud' is required"}]
            )
        data = await upload.read()
        name = upload.filename or ""
        suffix = name[name.rfind(".") :].lower() if "." in name else ""
        params = form.get("params")
        if isinstance(params, UploadFile):
            params = (await params.read()).decode("utf-8", "replace")
        obj = parse_json(params, "params") if params else {}
        opts = validate_model(schemas.PlanOptionsIn, obj, ("body", "params"))
    finally:
        await form.close()
    return data, suffix, opts


# ----------------------------------------------------------------------------------- planning
def resolve_hand(spec: str | dict, hands: dict[str, Hand]) -> str | Hand:
    """A planner hand spec: a loaded hand's name, or a validated inline profile.

    Names are looked up among the loaded hands only, never as file paths; inline profiles
    are built once and cached by content.
    """
    if isinstance(spec, str):
        if spec not in hands:
            raise UnknownHandError(f"unknown hand {spec!r}; available: {', '.join(hands)}")
        return spec
    try:
        return resolve_inline_hand(spec)
    except MultigraspError:
        raise
    except Exception as exc:  # a profile that validates but cannot be built is still bad input
        raise ProfileError(f"the profile could not be built: {exc}") from None


def plan_job(
    service: Service,
    opts: schemas.PlanOptionsIn,
    cloud: schemas.CloudIn | None = None,
    file: tuple[bytes, str] | None = None,
) -> dict:
    """Decode, plan and build the response body; runs on a planner thread."""
    from multigrasp.planning.cloud_io import load_cloud_bytes
    from multigrasp.planning.response import plan_response

    max_points = service.settings.max_points
    if file is not None:
        points, colors = load_cloud_bytes(*file)
        _check_points(len(points), max_points)
    else:
        points, colors = decode_cloud(cloud, max_points)
    kwargs = opts.planner_kwargs()
    kwargs["hand"] = resolve_hand(opts.hand, service.hands)
    try:
        result = service.planner.plan(points, colors=colors, **kwargs)
        body = plan_response(result, include_geometry=opts.include_geometry)
        # One id per request: the X-Request-ID header, the body and every log line agree.
        rid = current_request_id()
        if rid is not None:
            body["request_id"] = rid
        return body
    except MultigraspError:
        raise
    except Exception:
        log.exception("planner failed")
        raise ServiceError(
            500, "internal_error", "the planner failed; the error is logged"
        ) from None


def _problem_responses(*codes: int) -> dict:
    ref = {"$ref": "#/components/schemas/Problem"}
    return {
        c: {"description": HTTPStatus(c).phrase, "content": {PROBLEM_JSON: {"schema": ref}}}
        for c in codes
    }


#: Every route that needs the loaded service answers 503 while it starts or stops.
_NOT_READY = 503


def _ref(name: str) -> dict:
    return {"$ref": f"#/components/schemas/{name}"}


_PLAN_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": _ref("PlanRequest")},
            "multipart/form-data": {
                "schema": _ref("PlanMultipart"),
                "encoding": {"params": {"contentType": "application/json"}},
            },
        },
    }
}
_TRIAL_BODY = {
    "requestBody": {
        "required": True,
        "content": {"application/json": {"schema": _ref("TrialIn")}},
    }
}


def build_router() -> APIRouter:
    """The authenticated routes (v1 and the /grasps alias)."""
    router = APIRouter(dependencies=[Depends(require_token)])

    async def plan_grasps(request: Request, service: ServiceDep) -> JSONResponse:
        """Plan ranked, collision-free grasps on one cloud.

        JSON (``cloud.points`` or ``cloud.points_b64``) or ``multipart/form-data`` (file
        ``cloud``: .npy/.ply/.pcd, plus a ``params`` JSON field). The body is exactly
        ``multigrasp plan --json``.
        """
        settings = service.settings
        media = _media_type(request)
        if not (_is_json(media) or media == "multipart/form-data"):
            raise ServiceError(
                415,
                "unsupported_media_type",
                f"content type {media or '(none)'!r}; use application/json or multipart/form-data",
            )
        body = await read_body(request, settings.max_body_bytes)
        if media == "multipart/form-data":
            data, suffix, opts = await parse_multipart(request, body, settings.max_body_bytes)
            job = (opts, None, (data, suffix))
        else:
            req = await run_in_threadpool(
                lambda: validate_model(schemas.PlanRequest, parse_json(body))
            )
            job = (req, req.cloud, None)
        try:
            out = await service.pool.run(plan_job, service, *job)
        except PoolFullError as exc:
            service.metrics.rejected.inc()
            raise ServiceError(
                503, "overloaded", str(exc), {"Retry-After": str(settings.retry_after_s)}
            ) from None
        service.metrics.observe_plan(out)
        return JSONResponse(out)

    plan_kwargs = dict(
        methods=["POST"],
        response_model=None,
        responses={
            200: {"model": schemas.PlanResponse, "description": "ranked grasps"},
            **_problem_responses(400, 401, 404, 413, 415, 422, 503),
        },
        openapi_extra=_PLAN_BODY,
    )
    router.add_api_route(
        "/v1/grasps", plan_grasps, operation_id="plan_grasps", tags=["planning"], **plan_kwargs
    )
    router.add_api_route(
        "/grasps",
        plan_grasps,
        operation_id="plan_grasps_alias",
        summary="Plan Grasps (alias of POST /v1/grasps)",
        tags=["planning"],
        **plan_kwargs,
    )

    @router.post(
        "/v1/trials",
        status_code=201,
        response_model=schemas.TrialOut,
        responses={
            200: {"model": schemas.TrialOut, "description": "already stored (same trial_id)"},
            **_problem_responses(400, 401, 404, 409, 413, 415, 422, 503),
        },
        openapi_extra=_TRIAL_BODY,
        tags=["trials"],
    )
    async def post_trial(request: Request, service: ServiceDep) -> JSONResponse:
        """Record one executed grasp's outcome; durable (committed to disk) before the 2xx.

        ``representation``, the three indices and ``hand`` come from a returned grasp.
        """
        media = _media_type(request)
        if not _is_json(media):
            raise ServiceError(
                415, "unsupported_media_type", f"content type {media or '(none)'!r}; use JSON"
            )
        body = await read_body(request, service.settings.max_body_bytes)
        t = validate_model(schemas.TrialIn, parse_json(body))
        trial = check_trial(t, service)
        try:
            trial_id, created = await run_in_threadpool(service.store.insert, trial)
        except TrialConflictError as exc:
            raise ServiceError(409, "trial_conflict", str(exc)) from None
        if created:
            service.metrics.trials.labels(t.hand, t.source, str(t.success).lower()).inc()
        count = await run_in_threadpool(service.store.count, t.hand)
        out = schemas.TrialOut(trial_id=trial_id, created=created, hand=t.hand, count=count)
        return JSONResponse(out.model_dump(), status_code=201 if created else 200)

    @router.get(
        "/v1/trials/{trial_id}",
        response_model=schemas.TrialRecord,
        responses=_problem_responses(401, 404, 422, 503),
        tags=["trials"],
    )
    async def get_trial(
        trial_id: Annotated[
            str, Path(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.:-]+$")
        ],
        service: ServiceDep,
    ) -> JSONResponse:
        """One stored trial, as it was posted (404 when no trial has that id)."""
        t = await run_in_threadpool(service.store.get, trial_id)
        if t is None:
            raise ServiceError(404, "trial_not_found", f"no trial {trial_id!r} is stored")
        out = schemas.TrialRecord(
            trial_id=t.trial_id,
            hand=t.hand,
            representation=t.representation.tolist(),
            angle_index=t.angle_index,
            depth_index=t.depth_index,
            grasp_type_index=t.grasp_type_index,
            success=t.success,
            source=t.source,
            request_id=t.request_id,
            metadata=t.metadata,
        )
        return JSONResponse(out.model_dump())

    @router.get(
        "/v1/hands",
        response_model=list[schemas.HandSummary],
        responses=_problem_responses(401, 503),
        tags=["hands"],
    )
    def list_hands(service: ServiceDep) -> list[schemas.HandSummary]:
        """The installed hand profiles."""
        return [hand_summary(h, service) for h in service.hands.values()]

    @router.get(
        "/v1/hands/{name}",
        response_model=schemas.HandDetail,
        responses=_problem_responses(401, 404, 503),
        tags=["hands"],
    )
    def get_hand_detail(name: str, service: ServiceDep) -> schemas.HandDetail:
        """One hand: joints, actuators, grasp types and its full profile."""
        hand = service.hands.get(name)
        if hand is None:
            raise UnknownHandError(f"unknown hand {name!r}; available: {', '.join(service.hands)}")
        return schemas.HandDetail(
            **hand_summary(hand, service).model_dump(),
            joints=hand.joint_names,
            grasp_types=[
                schemas.GraspTypeOut(
                    index=t.index, name=t.name, fingers=list(t.fingers), wrap=t.wrap
                )
                for t in hand.grasp_types
            ],
            profile=hand.profile.model_dump(mode="json"),
        )

    @router.get(
        "/v1/models",
        response_model=schemas.ModelsInfo,
        responses=_problem_responses(401, 503),
        tags=["hands"],
    )
    def get_models(service: ServiceDep) -> schemas.ModelsInfo:
        """The representation model and each hand's decision model (if one is shipped)."""
        rep = service.planner.representation
        decisions = []
        for name, hand in service.hands.items():
            policy = service.planner.decision_for(hand)
            decisions.append(
                schemas.DecisionInfo(
                    hand=name,
                    name=policy.name if policy is not None else None,
                    card=getattr(policy, "card", None) if policy is not None else None,
                )
            )
        return schemas.ModelsInfo(
            representation=schemas.RepresentationInfo(
                name=rep.name, num_angles=service.num_angles, depths=service.depths
            ),
            decision=decisions,
        )

    @router.get(
        "/metrics",
        response_class=Response,
        responses={
            200: {
                "content": {"text/plain": {"schema": {"type": "string"}}},
                "description": "Prometheus text",
            },
            **_problem_responses(401, 503),
        },
        tags=["operations"],
    )
    def metrics(service: ServiceDep) -> Response:
        """Prometheus metrics: requests, latency, planner stages, pool queue depth."""
        m = service.metrics
        m.queue_depth.set(service.pool.queue_depth)
        m.in_flight.set(service.pool.in_flight)
        return Response(generate_latest(m.registry), media_type=CONTENT_TYPE_LATEST)

    return router


def check_trial(t: schemas.TrialIn, service: Service) -> Trial:
    """A Trial after checking shapes and index ranges against the hand and representation."""
    hand = service.hands.get(t.hand)
    if hand is None:
        raise UnknownHandError(
            f"unknown hand {t.hand!r}; trials are stored for: {', '.join(service.hands)}"
        )
    A, D, C = service.num_angles, len(service.depths), len(hand.grasp_types)
    try:
        rep = np.asarray(t.representation, np.float32)
    except ValueError:
        rep = None
    if rep is None or rep.shape != (A, D, 2):
        shape = "ragged" if rep is None else tuple(rep.shape)
        raise ServiceError(
            422, "invalid_trial", f"representation must have shape ({A}, {D}, 2); got {shape}"
        )
    if not np.isfinite(rep).all():
        raise ServiceError(422, "invalid_trial", "representation must be finite")
    for field, value, n in (
        ("angle_index", t.angle_index, A),
        ("depth_index", t.depth_index, D),
        ("grasp_type_index", t.grasp_type_index, C),
    ):
        if value >= n:
            raise ServiceError(
                422, "invalid_trial", f"{field} {value} out of range 0..{n - 1} for {t.hand}"
            )
    return Trial(
        hand=t.hand,
        representation=rep,
        angle_index=t.angle_index,
        depth_index=t.depth_index,
        grasp_type_index=t.grasp_type_index,
        success=t.success,
        source=t.source,
        metadata=t.metadata,
        request_id=t.request_id,
        trial_id=t.trial_id,
    )


def hand_summary(hand: Hand, service: Service) -> schemas.HandSummary:
    policy = service.planner.decision_for(hand)
    return schemas.HandSummary(
        name=hand.name,
        description=hand.profile.description,
        num_joints=len(hand.joint_names),
        actuators=hand.actuator_names,
        num_grasp_types=len(hand.grasp_types),
        width_range=[hand.min_width, hand.max_width],
        ranking="decision-model" if policy is not None else "antipodal-prior",
    )


def _add_probes(app: FastAPI) -> None:
    @app.get("/healthz", response_model=schemas.Health, tags=["operations"], responses={})
    def healthz() -> schemas.Health:
        """Liveness: the process answers (never needs the token)."""
        return schemas.Health(status="ok", version=multigrasp.__version__)

    @app.get(
        "/readyz",
        response_model=schemas.Readiness,
        responses=_problem_responses(503),
        tags=["operations"],
    )
    def readyz(service: ServiceDep) -> schemas.Readiness:
        """Readiness: models loaded, trial store open (never needs the token)."""
        service.store.count()
        pool = service.pool
        return schemas.Readiness(
            ready=True,
            hands=list(service.hands),
            pool_size=pool.size,
            in_flight=pool.in_flight,
            queue_depth=pool.queue_depth,
            queue_size=pool.queue_size,
        )


# ------------------------------------------------------------------------------------ openapi
_DOC_MODELS = (
    schemas.PlanRequest,
    schemas.PlanOptionsIn,
    schemas.PlanMultipart,
    schemas.TrialIn,
    schemas.TrackCreate,
    schemas.TrackUpdateIn,
    schemas.Problem,
)


def build_openapi(app: FastAPI) -> dict:
    """The OpenAPI document, with the request models the routes parse themselves."""
    if app.openapi_schema:
        return app.openapi_schema
    doc = get_openapi(
        title=app.title,
        version=app.version,
        description=app.description,
        routes=app.routes,
    )
    comps = doc.setdefault("components", {}).setdefault("schemas", {})
    for model in _DOC_MODELS:
        js = model.model_json_schema(ref_template="#/components/schemas/{model}")
        for name, sub in js.pop("$defs", {}).items():
            comps.setdefault(name, sub)
        comps[model.__name__] = js
    settings: Settings = app.state.settings
    comps["PlanMultipart"]["properties"]["params"] = {
        "$ref": "#/components/schemas/PlanOptionsIn",
        "description": comps["PlanMultipart"]["properties"]["params"]["description"],
    }
    _exact_limits(comps, settings)
    _exact_security(doc, settings.api_token is not None)
    # Validation errors are problem documents too, not FastAPI's HTTPValidationError.
    for op in _operations(doc):
        if "422" in op.get("responses", {}):
            op["responses"]["422"] = _problem_responses(422)[422]
    for name in ("HTTPValidationError", "ValidationError"):
        comps.pop(name, None)
    doc["components"]["schemas"] = dict(sorted(comps.items()))
    app.openapi_schema = doc
    return doc


def _operations(doc: dict) -> list[dict]:
    return [op for item in doc.get("paths", {}).values() for op in item.values()]


def _exact_limits(comps: dict, settings: Settings) -> None:
    """The cloud's size limits as this server enforces them (MULTIGRASP_MAX_POINTS)."""
    props = comps["CloudIn"]["properties"]
    n = settings.max_points
    props["points"]["maxItems"] = props["colors"]["maxItems"] = n
    props["points_b64"]["maxLength"] = props["colors_b64"]["maxLength"] = 16 * n


def _exact_security(doc: dict, token: bool) -> None:
    """The bearer scheme only when a token is configured: then every route behind
    ``require_token`` states it and its 401, and every other route says ``security: []``;
    without a token no route needs credentials and none is documented."""
    scheme = "HTTPBearer"
    schemes = doc.get("components", {}).get("securitySchemes", {})
    for op in _operations(doc):
        protected = {scheme: []} in op.get("security", [])
        if token and protected:
            op["security"] = [{scheme: []}]
            op.setdefault("responses", {})["401"] = _problem_responses(401)[401]
            op["responses"] = dict(sorted(op["responses"].items()))
        else:
            op["security"] = []
            op.get("responses", {}).pop("401", None)
    if token:
        schemes[scheme] = {
            "type": "http",
            "scheme": "bearer",
            "description": "MULTIGRASP_API_TOKEN (Authorization: Bearer <token>)",
        }
    else:
        schemes.pop(scheme, None)
        if not schemes:
            doc.get("components", {}).pop("securitySchemes", None)


# ------------------------------------------------------------------------------------- docs
_STATIC = Path_(__file__).parent / "static"


def _add_docs(app: FastAPI) -> None:
    """Swagger UI at /docs and ReDoc at /redoc from the vendored assets under /static (a robot
    network has no internet to fetch them from a CDN)."""
    app.mount("/static", StaticFiles(directory=_STATIC), name="static")

    @app.get("/docs", include_in_schema=False)
    def swagger_ui() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url,
            title=f"{app.title} API",
            swagger_js_url="/static/swagger-ui/swagger-ui-bundle.js",
            swagger_css_url="/static/swagger-ui/swagger-ui.css",
            swagger_favicon_url="/static/swagger-ui/favicon-32x32.png",
            oauth2_redirect_url="/static/swagger-ui/oauth2-redirect.html",
        )

    @app.get("/redoc", include_in_schema=False)
    def redoc() -> HTMLResponse:
        return get_redoc_html(
            openapi_url=app.openapi_url,
            title=f"{app.title} API",
            redoc_js_url="/static/redoc/redoc.standalone.js",
            redoc_favicon_url="/static/swagger-ui/favicon-32x32.png",
            with_google_fonts=False,
        )


# -------------------------------------------------------------------------------------- app
def create_app(settings: Settings | None = None) -> FastAPI:
    """The FastAPI app. ``settings`` default: ``Settings()`` from ``MULTIGRASP_*`` env vars."""
    settings = settings or Settings()
    metrics = Metrics()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        logging.getLogger("multigrasp").setLevel(settings.log_level.upper())
        planner, hands = await run_in_threadpool(_load_planner, settings)
        store = await run_in_threadpool(open_store, settings.trials_target)
        pool = WorkerPool(settings.pool_size, settings.queue_size)
        app.state.service = Service(settings, planner, hands, store, pool, metrics)
        log.info(
            "multigrasp ready: hands %s, pool %d + queue %d, store %s",
            ", ".join(hands),
            pool.size,
            pool.queue_size,
            describe(settings.trials_target),
        )
        try:
            yield
        finally:
            app.state.service = None
            pool.shutdown(wait=True)
            store.close()

    app = FastAPI(
        title="multigrasp",
        version=multigrasp.__version__,
        description=(
            "Grasp planning for multi-finger robot hands: one partial-view point cloud in, "
            "ranked collision-free grasps (wrist pose, pre-grasp, posture, grasp type) out. "
            "Units: metres, radians. Errors are application/problem+json."
        ),
        lifespan=lifespan,
        # /docs and /redoc are served below from the package's own assets (no CDN).
        docs_url=None,
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.service = None
    _install_error_handlers(app)
    _add_probes(app)
    app.include_router(build_router())
    app.include_router(viewer.router)
    _add_docs(app)
    from multigrasp.service.tracks import build_tracks_router  # it imports this module

    app.include_router(build_tracks_router())
    app.add_middleware(_MetricsMiddleware, metrics=metrics)
    # Outermost: the request id is set before anything else runs, and every response has it.
    app.add_middleware(RequestIdMiddleware)
    app.openapi = lambda: build_openapi(app)
    return app
