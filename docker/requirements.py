"""Print the image's pip requirements from pyproject.toml (one per line).

The runtime dependencies and the named extras, with torch left out (the Dockerfile installs the
CPU wheel first, from a local file or PyTorch's CPU index) and ``open3d`` left out too: the
Dockerfile installs its CPU-only build (``open3d-cpu``: the same module without the CUDA
kernels, a third of the size) without its declared dependencies, most of which serve Jupyter
(ipywidgets, nbformat: IPython, jedi, ~70 MB); ``import open3d`` needs only dash (its plotly
viewer is imported eagerly), which is listed instead.
Usage: python3 docker/requirements.py pyproject.toml [EXTRA ...]   (the requirements)
       python3 docker/requirements.py pyproject.toml --open3d     (the open3d-cpu requirement)
"""

import re
import sys

import tomllib

OPEN3D_CPU = "open3d-cpu>=0.18"
OPEN3D_IMPORT_DEPS = ["dash>=2.6"]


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
        out += OPEN3D_IMPORT_DEPS if name == "open3d" else [req]
    return sorted(set(out))


if __name__ == "__main__":
    if sys.argv[2:] == ["--open3d"]:
        print(OPEN3D_CPU)
    else:
        print("\n".join(requirements(sys.argv[1], sys.argv[2:])))
