"""The Docker image's size and what takes the space (after `make docker`).

Reports the image's size, its layers (`docker history`), the biggest installed Python
distributions in /opt/venv and the biggest Debian packages of the base, measured inside the
image with du and dpkg-query. Writes its section of bench/RESULTS.md with ``--write``.
Usage: python bench/image_size.py [--image multigrasp:latest] [--write]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import table, write_section  # noqa: E402

DOCKER = "/usr/bin/docker" if os.path.exists("/usr/bin/docker") else shutil.which("docker")


def sh(*args: str) -> str:
    return subprocess.run([DOCKER, *args], capture_output=True, text=True, check=True).stdout


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--image", default="multigrasp:latest")
    ap.add_argument("--top", type=int, default=12)
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()
    size = int(sh("image", "inspect", "-f", "{{.Size}}", args.image)) / 1e6
    layers = []
    history = sh("history", "--no-trunc", "--format", "{{.Size}}\t{{.CreatedBy}}", args.image)
    for line in history.splitlines():
        s, cmd = line.split("\t", 1)
        if s not in ("0B", "0"):
            cmd = cmd.replace("/bin/sh -c ", "").replace("#(nop) ", "").strip()
            layers.append([s, (cmd[:90] + "…") if len(cmd) > 90 else cmd])
    site = "/opt/venv/lib/python3*/site-packages"
    du = sh("run", "--rm", "--entrypoint", "sh", args.image, "-c",
            f"du -sm {site}/* | sort -rn | head -{args.top}; echo; du -sm /opt/venv")
    py, total = du.strip().split("\n\n")
    py_rows = [[line.split("\t")[1].rsplit("/", 1)[-1], line.split("\t")[0]]
               for line in py.splitlines()]
    deb = sh("run", "--rm", "--entrypoint", "sh", args.image, "-c",
             "dpkg-query -Wf '${Installed-Size}\\t${Package}\\n' | sort -rn | head -"
             f"{args.top}; dpkg-query -Wf '${{Installed-Size}}\\n' | "
             "awk '{s+=$1} END {print s}'")
    deb_lines = deb.strip().splitlines()
    deb_rows = [[ln.split("\t")[1], f"{int(ln.split(chr(9))[0]) / 1024:.0f}"]
                for ln in deb_lines[:-1]]
    deb_total = int(deb_lines[-1]) / 1024
    body = (
        f"Image `{args.image}`: **{size:.0f} MB** (docker's uncompressed size); /opt/venv "
        f"{total.split()[0]} MiB, Debian packages {deb_total:.0f} MiB. Left out by the "
        "Dockerfile: the Mesa GL drivers (empty libglx-mesa0/libegl-mesa0 packages: libGL and "
        "libEGL are loaded by Open3D, never used; ~200 MB with LLVM, Z3, ICU), usrmerge and "
        "perl in the local base (~50 MB), Open3D's Jupyter dependencies (~70 MB), torch's C++ "
        "headers, test suites, pip and setuptools. What remains is mostly torch's CPU build "
        "and Open3D's CPU build.\n\nLayers with content:\n\n"
        + table(["size", "step"], layers)
        + "\n\nBiggest Python packages in /opt/venv:\n\n"
        + table(["package", "MiB"], py_rows)
        + "\n\nBiggest Debian packages (installed size):\n\n"
        + table(["package", "MiB"], deb_rows)
    )
    if args.write:
        write_section("Docker image size (bench/image_size.py)", body)
    else:
        print(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
