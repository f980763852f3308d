"""multigrasp.examples: sample clouds shipped with the package, and short scripts.

Each sample is a PLY cloud rendered by the simulator's overhead depth camera (``multigrasp sim
render``: camera frame, OpenCV axes, metres, depth noise included, subsampled to 40k points) with
a sidecar JSON holding its 4×4 camera→world pose (world z up, table top at z = 0), the form
``multigrasp plan --camera-pose`` reads.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["SAMPLES", "sample", "sample_path"]

HERE = Path(__file__).resolve().parent

#: The shipped samples: name → what is on the table.
SAMPLES: dict[str, str] = {
    "tabletop": "four builtin objects (a blob, an adversarial union, a flat box, a wedge)",
    "household": "a rolling pin and a mug",
    "clutter": "eight builtin objects, some touching",
}


def sample_path(name: str) -> Path:
    """The PLY file of sample ``name`` (its camera pose is the ``.json`` beside it)."""
    if name not in SAMPLES:
        raise KeyError(f"no sample {name!r}; choose from {sorted(SAMPLES)}")
    return HERE / f"{name}.ply"


def sample(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Sample ``name`` as (points (N,3) float32 m camera frame, camera_pose (4,4) float64)."""
    from multigrasp.planning.cloud_io import load_cloud

    path = sample_path(name)
    points, _ = load_cloud(path)
    pose = np.asarray(json.loads(path.with_suffix(".json").read_text())["camera_pose"])
    return points, pose
