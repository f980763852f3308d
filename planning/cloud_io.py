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


_PLY_SIZES = {
    **dict.fromkeys(("char", "uchar", "int8", "uint8"), 1),
    **dict.fromkeys(("short", "ushort", "int16", "uint16"), 2),
    **dict.fromkeys(("int", "uint", "int32", "uint32", "float", "float32"), 4),
    **dict.fromkeys(("double", "float64"), 8),
}


def check_ply_complete(data: bytes) -> None:
    """InvalidCloudError unless a PLY file holds all the rows its header declares.

    Open3D reads a truncated PLY "successfully", filling the missing rows with uninitialised
    memory; so the header is checked here: for a binary file with fixed-size properties the
    exact body size, for an ASCII file the number of data lines.
    """
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise InvalidCloudError("not a PLY file: no 'ply ... end_header' header")
    nl = data.find(b"\n", end)
    body = data[nl + 1 :] if nl >= 0 else b""
    fmt, size, rows, count, fixed = "", 0, 0, 0, True
    for line in data[:end].decode("ascii", "replace").splitlines():
        words = line.split()
        if not words:
            continue
        if words[0] == "format" and len(words) > 1:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            rows += int(words[2])
            count = int(words[2])
        elif words[0] == "property" and len(words) >= 3:
            if words[1] == "list" or words[1] not in _PLY_SIZES:
                fixed = False
            else:
                size += _PLY_SIZES[words[1]] * count
    if fmt == "ascii":
        if sum(1 for x in body.splitlines() if x.strip()) < rows:
            raise InvalidCloudError(f"truncated PLY: fewer than the {rows} rows declared")
    elif fixed and len(body) < size:
        raise InvalidCloudError(f"truncated PLY: {len(body)} bytes of data, {size} declared")


def load_cloud_bytes(data: bytes, suffix: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Points (N,3) float32 metres and colours (N,3) float32 in [0,1] or None."""
    suffix = suffix.lower()
    if suffix not in SUFFIXES:
        raise InvalidCloudError(f"unsupported cloud format {suffix!r}; use one of {SUFFIXES}")
    if suffix == ".npy":
        return load_npy_bytes(data), None
    if len(data) == 0:
        raise InvalidCloudError(f"empty {suffix} file")
    if suffix == ".ply":
        check_ply_complete(data)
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
