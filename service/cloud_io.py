"""Reading point clouds from files and bytes: .npy (never unpickled), .ply and .pcd (Open3D)."""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path

import numpy as np
import open3d as o3d

from multigrasp.errors import InvalidCloudError

SUFFIXES = (".npy", ".ply", ".pcd")


def load_npy_bytes(data: bytes) -> np.ndarray:
    """(N,3) float32 from .npy bytes; object arrays (pickles) are refused."""
    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except ValueError as exc:
        raise InvalidCloudError(f"not a plain numeric .npy array: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - numpy raises many types on garbage
        raise InvalidCloudError(f"unreadable .npy data: {exc}") from None
    if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "fiu":
        raise InvalidCloudError(f".npy array must be numeric; got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] not in (3, 6):
        raise InvalidCloudError(f".npy cloud must have shape (N, 3) or (N, 6); got {arr.shape}")
    return arr[:, :3].astype(np.float32)


def load_cloud_bytes(data: bytes, suffix: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Points (N,3) float32 metres and colours (N,3) float32 in [0,1] or None."""
    suffix = suffix.lower()
    if suffix not in SUFFIXES:
        raise InvalidCloudError(f"unsupported cloud format {suffix!r}; use one of {SUFFIXES}")
    if suffix == ".npy":
        return load_npy_bytes(data), None
    if len(data) == 0:
        raise InvalidCloudError(f"empty {suffix} file")
    # Open3D reads only from paths; a private temporary file keeps concurrent requests apart.
    fd, path = tempfile.mkstemp(suffix=suffix)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        pcd = o3d.t.io.read_point_cloud(path)
    finally:
        os.unlink(path)
    if "positions" not in pcd.point or len(pcd.point.positions) == 0:
        raise InvalidCloudError(f"the {suffix} file holds no points (truncated or malformed?)")
    pts = pcd.point.positions.numpy().astype(np.float32)
    colors = None
    if "colors" in pcd.point:
        c = pcd.point.colors.numpy().astype(np.float32)
        colors = c / 255.0 if c.max(initial=0) > 1.0 else c
    return pts, colors


def load_cloud(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Points and colours from a .npy, .ply or .pcd file."""
    path = Path(path)
    if not path.is_file():
        raise InvalidCloudError(f"no such cloud file: {path}")
    return load_cloud_bytes(path.read_bytes(), path.suffix)
