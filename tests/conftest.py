"""Test-wide settings."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _private_decomposition_cache(tmp_path_factory):
    """Convex decompositions of loaded meshes go to a temporary cache, not the user's
    ``~/.cache`` (``sim.decomposition``); spawned simulator workers inherit it."""
    saved = os.environ.get("MULTIGRASP_CACHE_DIR")
    os.environ["MULTIGRASP_CACHE_DIR"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if saved is None:
        os.environ.pop("MULTIGRASP_CACHE_DIR", None)
    else:
        os.environ["MULTIGRASP_CACHE_DIR"] = saved


from pgserver import postgres_server, postgres_url  # noqa: E402,F401  (fixtures)
