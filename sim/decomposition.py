"""Approximate convex decomposition of loaded meshes, for the physics.

MuJoCo and FCL collide convex pieces: a non-convex mesh given to them whole is simulated as its
hull, which fills a ring's hole, a bowl's inside, a mug's opening. A loaded piece that is
markedly non-convex is therefore split into convex parts with V-HACD (the ``vhacdx`` binding
that trimesh uses). V-HACD is deterministic but takes about a second per mesh, so its parts are
cached on disk, keyed by the mesh's exact vertices and faces and the parameters.

Cache folder: ``$MULTIGRASP_CACHE_DIR/hulls``, else ``$XDG_CACHE_HOME/multigrasp/hulls``, else
``~/.cache/multigrasp/hulls``. An unwritable cache only costs the recomputation.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np
import trimesh

__all__ = ["SOLIDITY_MIN", "cache_dir", "convex_parts"]

#: A piece whose volume is at least this fraction of its hull's is simulated as its hull: the
#: hull adds little, and one part is cheaper than many.
SOLIDITY_MIN: float = 0.9

# V-HACD settings: 16 parts on a 50k-voxel grid keep a 5 cm hole open within ~2 mm and run in
# ~1 s for a 65k-face mesh on one core. The key includes them: a change recomputes.
_VHACD = {
    "maxConvexHulls": 16,
    "resolution": 50_000,
    "maxNumVerticesPerCH": 64,
    "asyncACD": False,  # one thread: the sim's workers are pinned to one each
}
_KEY_VERSION = "vhacd-1"


def cache_dir() -> Path:
    """The folder holding cached decompositions (see the module docstring)."""
    if root := os.environ.get("MULTIGRASP_CACHE_DIR"):
        return Path(root) / "hulls"
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "multigrasp" / "hulls"


def convex_parts(piece: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """Convex parts (m, the piece's frame) whose union approximates one connected piece.

    Returns ``[hull]`` when the piece is nearly convex: watertight with volume at least
    ``SOLIDITY_MIN`` of its hull's, or a decomposition that removes less than that (an open
    scan of a convex object). Otherwise the V-HACD parts, each a solid convex mesh.
    """
    hull = piece.convex_hull
    if piece.is_volume and piece.volume >= SOLIDITY_MIN * hull.volume:
        return [hull]
    parts = _decomposition(piece)
    parts = [p for p in parts if p.is_volume and p.volume > 0.0]
    if len(parts) < 2 or sum(p.volume for p in parts) >= SOLIDITY_MIN * hull.volume:
        return [hull]
    return parts


def _decomposition(piece: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """V-HACD parts of ``piece``, from the cache when it has them."""
    v = np.ascontiguousarray(piece.vertices, dtype=np.float64)
    f = np.ascontiguousarray(piece.faces, dtype=np.int64)
    h = hashlib.sha256(f"{_KEY_VERSION}{sorted(_VHACD.items())}".encode())
    h.update(v.tobytes())
    h.update(f.tobytes())
    path = cache_dir() / f"{h.hexdigest()[:24]}.npz"
    try:
        with np.load(path) as z:
            return _unpack(z["vertices"], z["faces"], z["vertex_counts"], z["face_counts"])
    except (OSError, KeyError, ValueError):
        pass  # absent or unreadable: compute it again
    from trimesh.decomposition import convex_decomposition  # imports vhacdx

    parts = [trimesh.Trimesh(**kw) for kw in convex_decomposition(piece, **_VHACD)]
    parts = [p.convex_hull for p in parts if len(p.faces) >= 4]
    _store(path, parts)
    return parts


def _unpack(
    vertices: np.ndarray, faces: np.ndarray, nv: np.ndarray, nf: np.ndarray
) -> list[trimesh.Trimesh]:
    vs = np.split(vertices, np.cumsum(nv)[:-1])
    fs = np.split(faces, np.cumsum(nf)[:-1])
    return [trimesh.Trimesh(a, b, process=False) for a, b in zip(vs, fs, strict=True)]


def _store(path: Path, parts: list[trimesh.Trimesh]) -> None:
    """Write atomically (a temporary file renamed), so a worker never reads half a file."""
    if not parts:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    except OSError:
        return  # a read-only home: the parts are still returned, only not kept
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(
                fh,
                vertices=np.concatenate([p.vertices for p in parts]),
                faces=np.concatenate([p.faces for p in parts]),
                vertex_counts=np.array([len(p.vertices) for p in parts]),
                face_counts=np.array([len(p.faces) for p in parts]),
            )
        os.replace(tmp, path)
    except OSError:
        Path(tmp).unlink(missing_ok=True)
