"""The SDK's exception tree (httpx-style: small and typed).

MultigraspClientError
├── ApiError          the service answered 4xx/5xx (status, code, detail from problem+json)
├── TransportError    no answer: connection refused/reset, protocol error
└── TimeoutError      no answer in time (also a builtins.TimeoutError)
"""

from __future__ import annotations

import builtins


class MultigraspClientError(Exception):
    """Base of every error the SDK raises."""


class ApiError(MultigraspClientError):
    """The service answered with an error status.

    Attributes: status (HTTP), code (stable machine-readable, e.g. ``invalid_cloud``), detail
    (human-readable), body (the problem+json mapping, or {} when the body was not one).
    """

    def __init__(self, status: int, code: str, detail: str, body: dict | None = None):
        super().__init__(f"{status} {code}: {detail}")
        self.status = status
        self.code = code
        self.detail = detail
        self.body = body or {}


class TransportError(MultigraspClientError):
    """The request did not get an answer (after the retries)."""


class TimeoutError(TransportError, builtins.TimeoutError):  # noqa: A001 - httpx-like name
    """The request timed out (after the retries)."""


__all__ = ["ApiError", "MultigraspClientError", "TimeoutError", "TransportError"]
