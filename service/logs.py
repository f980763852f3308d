"""Structured logs and request ids (docs/design.md §15).

Every HTTP request gets an id: the client's ``X-Request-ID`` when it is a safe token (at most
128 characters of ``[A-Za-z0-9._:-]``), else a fresh uuid4 hex. It is echoed in the response's
``X-Request-ID`` header, is the ``request_id`` of a plan response, and is attached to every log
record emitted while the request runs (a context variable, so planner threads that copy the
context see it too). With ``MULTIGRASP_LOG_FORMAT=json`` (the image's default) each record is
one JSON object per line (python-json-logger): ``time, level, logger, message, request_id`` and
the access fields ``method, path, status, duration_ms, client``.
"""

from __future__ import annotations

import contextvars
import logging
import re
import time
import uuid
from typing import Any

REQUEST_ID_HEADER = "X-Request-ID"
_SAFE_ID = re.compile(r"^[A-Za-z0-9._:-]{1,128}$")

request_id_var: contextvars.ContextVar[str | None] = contextvars.ContextVar(
    "multigrasp_request_id", default=None
)
access_log = logging.getLogger("multigrasp.access")


def current_request_id() -> str | None:
    """The id of the request being served in this context, or None outside one."""
    return request_id_var.get()


def choose_request_id(incoming: str | None) -> str:
    """The client's id when it is a safe token, else a new one (no log injection)."""
    if incoming and _SAFE_ID.match(incoming):
        return incoming
    return uuid.uuid4().hex


class RequestIdFilter(logging.Filter):
    """Adds ``request_id`` (None outside a request) to every record."""

    def filter(self, record: logging.LogRecord) -> bool:
        record.__dict__.pop("color_message", None)  # uvicorn's ANSI copy of the message
        if not hasattr(record, "request_id"):
            record.request_id = request_id_var.get()
        return True


def logging_config(level: str = "info", fmt: str = "json") -> dict[str, Any]:
    """A ``logging.config.dictConfig`` for the server (uvicorn's ``log_config``): one handler on
    stderr, JSON or plain text, the request id on every record; uvicorn's own access log is
    replaced by ``multigrasp.access`` (which knows the request id and the route)."""
    if fmt == "json":
        formatter = {
            "()": "pythonjsonlogger.json.JsonFormatter",
            "fmt": "%(asctime)s %(levelname)s %(name)s %(message)s %(request_id)s",
            "rename_fields": {"asctime": "time", "levelname": "level", "name": "logger"},
            "datefmt": "%Y-%m-%dT%H:%M:%S%z",
        }
    else:
        formatter = {"format": "%(asctime)s %(levelname)s %(name)s [%(request_id)s] %(message)s"}
    lvl = level.upper()
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "filters": {"request_id": {"()": RequestIdFilter}},
        "formatters": {"default": formatter},
        "handlers": {
            "default": {
                "class": "logging.StreamHandler",
                "stream": "ext://sys.stderr",
                "formatter": "default",
                "filters": ["request_id"],
            }
        },
        "loggers": {
            "uvicorn": {"handlers": ["default"], "level": lvl, "propagate": False},
            "uvicorn.error": {"level": lvl},
            "uvicorn.access": {"handlers": [], "level": "WARNING", "propagate": False},
            "multigrasp": {"handlers": ["default"], "level": lvl, "propagate": False},
        },
    }


class RequestIdMiddleware:
    """ASGI middleware: picks the request id, sets it for the request's context, echoes it in
    ``X-Request-ID`` and writes one access record per request."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        incoming = None
        for name, value in scope.get("headers", ()):
            if name == b"x-request-id":
                incoming = value.decode("latin-1")
                break
        rid = choose_request_id(incoming)
        token = request_id_var.set(rid)
        scope.setdefault("state", {})["request_id"] = rid
        status = {"code": 500}

        async def send_with_id(message):
            if message["type"] == "http.response.start":
                status["code"] = message["status"]
                headers = [(k, v) for k, v in message.get("headers", []) if k != b"x-request-id"]
                headers.append((b"x-request-id", rid.encode()))
                message = {**message, "headers": headers}
            await send(message)

        t0 = time.perf_counter()
        try:
            await self.app(scope, receive, send_with_id)
        finally:
            client = scope.get("client")
            access_log.info(
                "%s %s %d",
                scope.get("method", ""),
                scope.get("path", ""),
                status["code"],
                extra={
                    "method": scope.get("method", ""),
                    "path": scope.get("path", ""),
                    "status": status["code"],
                    "duration_ms": round((time.perf_counter() - t0) * 1000, 2),
                    "client": client[0] if client else None,
                },
            )
            request_id_var.reset(token)
