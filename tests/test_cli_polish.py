"""CLI polish: help on every option, a missing extra named, a closed pipe ends quietly, the
table shows the approach."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import textwrap

import pytest

from multigrasp.cli import build_parser, main
from multigrasp.examples import sample_path

# `plan` and `train` declare their flags from the plan/train option models (their own help).
OWN_HELP = {"plan", "train"}


def _subparsers(parser: argparse.ArgumentParser, prefix: str = ""):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                path = f"{prefix} {name}".strip()
                yield path, sub
                yield from _subparsers(sub, path)


def test_every_option_has_help():
    missing = []
    for path, sub in _subparsers(build_parser()):
        if path in OWN_HELP:
            continue
        for action in sub._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            if not action.help:
                missing.append(f"{path} {'/'.join(action.option_strings) or action.dest}")
    assert missing == []


def test_missing_extras_are_named():
    """With the server, sim and client dependencies blocked, each command names its extra."""
    code = textwrap.dedent(
        """
        import importlib.abc, sys
        BLOCK = {"uvicorn", "fastapi", "mujoco", "httpx"}
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in BLOCK:
                    raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        sys.meta_path.insert(0, Block())
        from multigrasp.cli import main
        print("serve", main(["serve"]))
        print("bench", main(["sim", "bench", "--scenes", "1"]))
        try:
            import multigrasp.client
        except ModuleNotFoundError as exc:
            print("client:", exc)
        """
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "Traceback" not in r.stderr, r.stderr
    assert "serve 2" in r.stdout and "bench 2" in r.stdout
    assert "pip install 'multigrasp[server]'" in r.stderr
    assert "pip install 'multigrasp[sim]'" in r.stderr
    assert "client: multigrasp.client needs httpx: pip install 'multigrasp[client]'" in r.stdout


class _ClosedPipe:
    """A stdout whose reader has gone: every write raises EPIPE, as after `| head`."""

    def __init__(self, fd: int):
        self.fd = fd

    def write(self, text: str) -> int:
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self) -> None:
        pass

    def fileno(self) -> int:
        return self.fd


def test_closed_pipe_ends_quietly(monkeypatch, capsys, tmp_path):
    """The handler: exit 1, no traceback, and stdout's descriptor now points at /dev/null (so
    Python's own flush at exit cannot raise again)."""
    r, w = os.pipe()
    try:
        monkeypatch.setattr(sys, "stdout", _ClosedPipe(w))
        assert main(["openapi", "--out", "-"]) == 1
        os.write(w, b"x")  # w is /dev/null now: nothing reaches the pipe
        os.close(w)
        assert os.read(r, 10) == b""
    finally:
        os.close(r)
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.slow
def test_closed_pipe_ends_quietly_in_a_shell():
    """The real thing: `multigrasp plan ... --json | head -c 64`."""
    ply = sample_path("tabletop")
    cmd = f"{sys.executable} -m multigrasp.cli plan {ply} --no-collision --geometry --top-k 100"
    r = subprocess.run(
        ["bash", "-c", f"set -o pipefail; {cmd} --json | head -c 64"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.stdout.startswith('{"request_id"') and r.returncode == 1
    assert "Traceback" not in r.stderr and "BrokenPipe" not in r.stderr, r.stderr


def test_table_shows_the_approach(capsys):
    ply = sample_path("household")
    assert (
        main(["plan", str(ply), "--camera-pose", str(ply.with_suffix(".json")), "--top-k", "2"])
        == 0
    )
    lines = capsys.readouterr().out.splitlines()
    assert "approach" in lines[0]
    row = lines[1].split("]")[1].strip().lstrip("[").split()
    ax = [float(v) for v in row]
    assert abs(sum(v * v for v in ax) - 1) < 0.03  # a unit vector (2 decimals)
    assert ax[2] > 0.5  # from the camera's side, into the table


@pytest.mark.parametrize(
    "argv",
    [
        ["sim", "render", "--out", "x.txt"],
        ["sim", "render", "--out", "a.ply", "--categories", "nope"],
    ],
)
def test_sim_render_bad_input(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert "multigrasp: error" in capsys.readouterr().err
