"""The Docker image gets every package directory the wheel is built from."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parent.parent


def _package_roots() -> set[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    dirs = project["tool"]["setuptools"]["package-dir"].values()
    return {d.split("/")[0] for d in dirs}


def test_the_image_copies_every_package_directory():
    dockerfile = (ROOT / "docker" / "Dockerfile").read_text()
    copied = set(re.findall(r"^COPY (\S+) /src/\1\s*$", dockerfile, re.MULTILINE))
    assert _package_roots() <= copied, _package_roots() - copied


def test_the_build_context_lets_every_package_directory_in():
    allowed = {
        line[1:].rstrip("/")
        for line in (ROOT / ".dockerignore").read_text().splitlines()
        if line.startswith("!")
    }
    assert _package_roots() <= allowed, _package_roots() - allowed


def test_every_python_package_is_in_the_wheel():
    # an editable install finds subpackages by path; a wheel holds only the listed ones
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    listed = set(project["tool"]["setuptools"]["package-dir"].values())
    on_disk = {
        str(p.parent.relative_to(ROOT))
        for p in ROOT.glob("*/**/__init__.py")
        if not any(part.startswith(".") or part in ("tests", "bench") for part in p.parts)
    }
    assert on_disk <= listed, on_disk - listed


def test_the_local_base_image_is_not_made_without_mmdebstrap(tmp_path):
    """A missing mmdebstrap must stop base.sh before `docker import`: an empty image under
    the base's name would be reused by every later build."""
    import subprocess

    calls = tmp_path / "docker-calls"
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "docker").write_text(f'#!/bin/sh\necho "$@" >> {calls}\n')
    (fake / "docker").chmod(0o755)
    for tool in ("sh", "grep", "mktemp", "rm", "cat"):  # what base.sh may run before the check
        found = subprocess.run(["sh", "-c", f"command -v {tool}"], capture_output=True, text=True)
        if found.stdout.strip():
            (fake / tool).symlink_to(found.stdout.strip())
    done = subprocess.run(
        [str(fake / "sh"), str(ROOT / "docker" / "base.sh"), "test-base", str(fake / "docker")],
        env={"PATH": str(fake)},
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0
    assert "mmdebstrap is missing" in done.stderr
    assert not calls.exists()
