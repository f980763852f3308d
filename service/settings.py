"""Service settings (docs/design.md §9): every field is read from a ``MULTIGRASP_<NAME>`` env var.

Defaults suit one robot cell on one machine: the service binds to localhost, plans on a few
threads, and accepts one 640×480 depth frame (307 200 points) with a wide margin.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


def _default_pool_size() -> int:
    return max(1, min(4, os.cpu_count() or 1))


class Settings(BaseSettings):
    """Service configuration; ``Settings()`` reads ``MULTIGRASP_*`` from the environment."""

    model_config = SettingsConfigDict(env_prefix="MULTIGRASP_", extra="ignore")

    host: str = Field("127.0.0.1", description="bind address of `multigrasp serve`")
    port: int = Field(8080, ge=0, le=65535, description="TCP port of `multigrasp serve`")
    workers: int = Field(1, ge=1, le=64, description="uvicorn worker processes")
    pool_size: int = Field(
        default_factory=_default_pool_size, ge=1, le=256, description="planner threads"
    )
    # As many waiting as running: a request never waits more than about one plan's time, and
    # beyond that the client gets a fast 503 to retry elsewhere instead of a growing latency.
    queue_size: int = Field(
        default_factory=_default_pool_size,
        ge=0,
        le=10_000,
        description="plan requests that may wait for a free planner thread",
    )
    max_body_bytes: int = Field(64 * 2**20, ge=1024, description="largest request body (bytes)")
    max_points: int = Field(1_500_000, ge=10, description="most points in one cloud")
    data_dir: Path = Field(Path("data"), description="folder of the trial store trials.sqlite")
    database_url: str | None = Field(
        None,
        description=(
            "the trial store: postgresql://user:password@host:port/db for a store shared by "
            "several services, or a SQLite path / sqlite:///path; default data_dir/trials.sqlite"
        ),
    )
    api_token: SecretStr | None = Field(
        None, description="when set, every route but /healthz and /readyz needs this bearer token"
    )
    log_level: Literal["critical", "error", "warning", "info", "debug"] = "info"
    log_format: Literal["json", "text"] = Field(
        "json", description="server logs: one JSON object per line, or plain text"
    )
    shutdown_timeout_s: float = Field(
        8.0,
        gt=0,
        le=3600,
        description=(
            "on SIGTERM, how long in-flight requests may finish before the server closes them "
            "(below docker stop's 10 s)"
        ),
    )
    retry_after_s: int = Field(1, ge=1, description="Retry-After (s) sent with a 503 pool-full")
    track_ttl_s: float = Field(
        30.0, gt=0, le=86_400, description="a track idle this long (s) expires (404 after)"
    )
    max_tracks: int = Field(
        16, ge=1, le=10_000, description="tracks held at once per process (then 503)"
    )
    preload_hands: list[str] | None = Field(
        None, description="hands (and their models) loaded at start-up; default: all shipped"
    )

    @field_validator("api_token", "database_url", mode="before")
    @classmethod
    def _empty_is_unset(cls, value):
        # Compose passes `${MULTIGRASP_API_TOKEN:-}` as an empty string when it is not set.
        return None if value == "" else value

    @property
    def trials_path(self) -> Path:
        """The SQLite file of the trial store."""
        return self.data_dir / "trials.sqlite"

    @property
    def trials_target(self) -> str | Path:
        """What :func:`multigrasp.trials.open_store` opens: the URL, else the SQLite file."""
        return self.database_url or self.trials_path
