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


def test_closed_pipe_ends_quietly():
    ply = sample_path("tabletop")
    cmd = [sys.executable, "-m", "multigrasp.cli", "plan", str(ply), "--no-collision"]
    cmd += ["--geometry", "--top-k", "100", "--json"]  # a body far larger than a pipe's buffer
    env = {**os.environ, "PYTHONUNBUFFERED": "0"}
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    assert p.stdout.read(64).startswith(b'{"request_id"')
    p.stdout.close()  # what `| head` does
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 1
    assert "Traceback" not in err and "BrokenPipe" not in err, err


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
