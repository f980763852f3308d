"""The OpenAPI document is exact: schemathesis `--checks all` against the live service, with
and without a token, finds no failure (bench/contract.py runs the same at 100 examples)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("schemathesis") is None, reason="schemathesis is not installed"
)


def _check(token: bool, examples: int) -> None:
    from contract import run_contract

    r = run_contract(token, max_examples=examples, seed=1)
    assert r["generated"] > 0, r["output"][-3000:]
    assert r["passed"], r["output"][-6000:] + "\n--- server log ---\n" + r["server_log"]


@pytest.mark.parametrize("token", [False, True], ids=["no-token", "token"])
def test_contract_smoke(token):
    """Three examples per operation and phase, every check (~30 s per service here)."""
    _check(token, examples=3)


@pytest.mark.slow
@pytest.mark.parametrize("token", [False, True], ids=["no-token", "token"])
def test_contract(token):
    _check(token, examples=30)
