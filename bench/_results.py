"""Shared helpers for the benchmarks: markdown tables, machine line, RESULTS.md sections."""

from __future__ import annotations

import os
import platform
import re
import resource
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far (MiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def table(header: list[str], rows: list[list]) -> str:
    def fmt(v):
        return f"{v:.1f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def write_section(name: str, body: str) -> None:
    """Replace (or append) the section `name` of bench/RESULTS.md, with the command and machine."""
    command = "python " + " ".join([os.path.relpath(sys.argv[0])] + sys.argv[1:])
    text = (
        f"<!-- {name}:begin -->\n## {name}\n\nCommand: `{command}`  \nMachine: {machine()}\n\n"
        f"{body}\n<!-- {name}:end -->"
    )
    old = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n"
    pattern = re.compile(
        rf"<!-- {re.escape(name)}:begin -->.*?<!-- {re.escape(name)}:end -->", re.S
    )
    new = pattern.sub(lambda _: text, old) if pattern.search(old) else old.rstrip() + "\n\n" + text
    RESULTS.write_text(new.rstrip() + "\n")
    print(text)


def full_resolution(scene):
    """The scene seen by a 640×480 D415 (~300k points, what the service gets from a camera)
    instead of the simulator's fast 424×240 stream."""
    from dataclasses import replace

    from multigrasp.sim.camera import DepthCamera

    return replace(scene, camera=DepthCamera(pose=scene.camera.pose))
