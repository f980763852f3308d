"""Print the image's pip requirements from pyproject.toml (one per line).

The runtime dependencies and the named extras, with ``open3d`` swapped for its CPU-only build
(``open3d-cpu``: the same module without the CUDA kernels, about a third of the size) and torch
left out (the Dockerfile installs the CPU wheel first, from a local file or PyTorch's CPU index).
Usage: python3 docker/requirements.py pyproject.toml [EXTRA ...]
"""

import re
import sys
import tomllib

OPEN3D_CPU = "open3d-cpu>=0.18"


def requirements(pyproject: str, extras: list[str]) -> list[str]:
    with open(pyproject, "rb") as f:
        project = tomllib.load(f)["project"]
    reqs = list(project["dependencies"])
    for extra in extras:
        reqs += project["optional-dependencies"][extra]
    out = []
    for req in reqs:
        name = re.split(r"[<>=!~\[; ]", req, maxsplit=1)[0].lower()
        if name == "torch":
            continue
        out.append(OPEN3D_CPU if name == "open3d" else req)
    return sorted(set(out))


if __name__ == "__main__":
    print("\n".join(requirements(sys.argv[1], sys.argv[2:])))
