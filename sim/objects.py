"""Procedural and loaded objects for simulated grasping scenes.

Every object is a watertight triangle mesh in its own frame with the origin at its centre of
mass (uniform density), plus the physical properties a simulator needs: mass (kg), friction
coefficient, and convex parts whose union is the shape (convex pieces are what MuJoCo and FCL
collide). Sizes are metres.

Generation is a pure function of a ``numpy.random.Generator``: the same generator state gives
the same object, vertex for vertex.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from .decomposition import convex_parts

__all__ = [
    "ALL_CATEGORIES",
    "CATEGORIES",
    "CLEARING_CATEGORIES",
    "KINDS",
    "MAX_SIZE",
    "MIN_SIZE",
    "SimObject",
    "load_objects",
    "make_object",
    "stable_poses",
]

CATEGORIES: tuple[str, ...] = (
    "hardware",
    "snack",
    "household",
    "toy",
    "ragdoll",
    "adversarial",
)

#: The shapes a cell leaves on the plate (issue 22), at realistic sizes: bottles and long
#: cylinders 5-8 cm across and 15-25 cm long (they mostly rest on their side), bowls and cups
#: (open shapes, thin walls), flat boxes up to the hand's 10 cm span, and irregular
#: scanned-like meshes (smoothly deformed, noisy surfaces). Kept out of ``CATEGORIES`` so that
#: the default mixed plates, and every number measured on them, stay what they were;
#: ``--categories`` selects them.
CLEARING_CATEGORIES: tuple[str, ...] = ("bottle", "open", "flat", "scanned")

#: Every builtin category.
ALL_CATEGORIES: tuple[str, ...] = CATEGORIES + CLEARING_CATEGORIES

#: Overall size range (largest bounding-box extent, m) of procedural objects.
MIN_SIZE: float = 0.025
MAX_SIZE: float = 0.36

# Effective densities (kg/m^3): packaged goods and plush toys are mostly air, so their solid
# mesh volume would give absurd masses at the material's true density.
_DENSITY: dict[str, tuple[float, float]] = {
    "hardware": (1200.0, 4000.0),
    "snack": (150.0, 700.0),
    "household": (300.0, 900.0),
    "toy": (150.0, 1000.0),
    "ragdoll": (50.0, 200.0),
    "adversarial": (300.0, 1200.0),
    # filled and empty bottles; ceramic and plastic shells (solid wall volume); packaging
    "bottle": (250.0, 900.0),
    "open": (900.0, 2200.0),
    "flat": (200.0, 700.0),
    "scanned": (200.0, 900.0),
}

_SECTIONS = 40  # facets around round primitives: ~0.3 mm chord error at r = 4 cm


@dataclass
class SimObject:
    """A rigid object for a scene.

    Attributes:
        mesh: watertight mesh in the object frame (m), origin at the centre of mass.
        name: short identifier, e.g. ``"household-bottle"`` or a file stem.
        category: one of ``CATEGORIES`` or ``"loaded"``.
        mass: kg.
        friction: Coulomb friction coefficient, 0.5..1.0 for procedural objects.
        convex_parts: convex meshes in the object frame whose union is ``mesh`` (overlaps
            allowed); a single part for convex shapes.
    """

    mesh: trimesh.Trimesh
    name: str
    category: str
    mass: float
    friction: float
    convex_parts: list[trimesh.Trimesh] = field(default_factory=list)

    @property
    def size(self) -> float:
        """Largest axis-aligned bounding-box extent of the mesh (m)."""
        return float(self.mesh.extents.max())


# ---------------------------------------------------------------------------------------------
# primitives


def _box(extents: tuple[float, float, float], center=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=np.asarray(extents, dtype=float))
    m.apply_translation(center)
    return m


def _cylinder(
    radius: float, height: float, center=(0.0, 0.0, 0.0), sections: int = _SECTIONS
) -> trimesh.Trimesh:
    """Cylinder along z, centred at ``center``; ``sections=6`` makes a hex prism."""
    m = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    m.apply_translation(center)
    return m


def _sphere(radius: float, center=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    m = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    m.apply_translation(center)
    return m


def _hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of (N,3) points (m) as a watertight mesh."""
    return trimesh.convex.convex_hull(np.asarray(points, dtype=float))


def _ring(radius: float, z: float, sections: int = _SECTIONS) -> np.ndarray:
    """(sections,3) points of a horizontal circle of ``radius`` at height ``z`` (m)."""
    a = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.full_like(a, z)], axis=1)


def _revolve(profile: list[tuple[float, float]]) -> trimesh.Trimesh:
    """Solid of revolution about z of an (r, z) profile that starts and ends on the axis."""
    return trimesh.creation.revolve(np.asarray(profile, dtype=float), sections=_SECTIONS)


def _union(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Boolean union (manifold3d); the result is watertight when the parts are."""
    return trimesh.boolean.union(parts, engine="manifold")


def _blob_points(rng: np.random.Generator, semi_axes: np.ndarray, n: int = 256) -> np.ndarray:
    """(n,3) points on a smoothly perturbed ellipsoid with ``semi_axes`` (3,) (m).

    Low-frequency radial bumps rather than i.i.d. noise: i.i.d. noise makes spiky hulls, bumps
    make the rounded lumps of stuffed toys.
    """
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    lobes = rng.normal(size=(3, 3))
    lobes /= np.linalg.norm(lobes, axis=1, keepdims=True)
    amp = rng.uniform(0.03, 0.12, size=3)
    freq = rng.uniform(1.0, 3.0, size=3)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=3)
    r = 1.0 + (amp * np.cos((d @ lobes.T) * freq + phase)).sum(axis=1)
    return d * r[:, None] * semi_axes


def _random_hull(rng: np.random.Generator, scale: float, k: int, center=(0.0, 0.0, 0.0)):
    """Convex hull of ``k`` anisotropic Gaussian points around ``center`` (m).

    A small octahedron at the centre is included so the hull always contains a ball around
    ``center``; unions built by chaining centres then overlap in volume, never just touch.
    """
    axes = scale * rng.uniform(0.4, 1.0, size=3)
    rot = trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3]
    pts = (rng.normal(size=(k, 3)) * axes) @ rot.T
    core = 0.15 * scale * np.vstack([np.eye(3), -np.eye(3)])
    return _hull(np.vstack([pts, core]) + np.asarray(center))


# ---------------------------------------------------------------------------------------------
# builders: rng -> (mesh, convex parts); sizes in metres

Built = tuple[trimesh.Trimesh, list[trimesh.Trimesh]]


def _rod(rng: np.random.Generator) -> Built:
    m = _cylinder(rng.uniform(0.005, 0.015), rng.uniform(0.06, 0.20))
    return m, [m]


def _l_bracket(rng: np.random.Generator) -> Built:
    a, b = rng.uniform(0.04, 0.10), rng.uniform(0.03, 0.08)
    w, t = rng.uniform(0.015, 0.04), rng.uniform(0.004, 0.01)
    base = _box((a, w, t), (a / 2, 0.0, t / 2))
    upright = _box((t, w, b), (t / 2, 0.0, b / 2))
    return _union([base, upright]), [base, upright]


def _nut(rng: np.random.Generator) -> Built:
    m = _cylinder(rng.uniform(0.0145, 0.03), rng.uniform(0.008, 0.025), sections=6)
    return m, [m]


def _bolt(rng: np.random.Generator) -> Built:
    r, length = rng.uniform(0.004, 0.008), rng.uniform(0.04, 0.10)
    hr, hh = rng.uniform(1.8, 2.4) * r, rng.uniform(0.005, 0.01)
    shaft = _cylinder(r, length, (0.0, 0.0, length / 2))
    # the head sinks 1 mm into the shaft so the union never meets on a coplanar face
    head = _cylinder(hr, hh, (0.0, 0.0, length + hh / 2 - 0.001), sections=6)
    return _union([shaft, head]), [shaft, head]


def _sorted_box(rng: np.random.Generator, thin, mid, long) -> Built:
    m = _box((rng.uniform(*thin), rng.uniform(*mid), rng.uniform(*long)))
    return m, [m]


def _snack_box(rng: np.random.Generator) -> Built:
    return _sorted_box(rng, (0.03, 0.07), (0.06, 0.12), (0.08, 0.20))


def _flat_box(rng: np.random.Generator) -> Built:
    return _sorted_box(rng, (0.01, 0.03), (0.04, 0.10), (0.08, 0.18))


def _can(rng: np.random.Generator) -> Built:
    m = _cylinder(rng.uniform(0.025, 0.04), rng.uniform(0.05, 0.13))
    return m, [m]


def _tube(rng: np.random.Generator) -> Built:
    m = _cylinder(rng.uniform(0.03, 0.038), rng.uniform(0.12, 0.20))
    return m, [m]


def _bottle(rng: np.random.Generator) -> Built:
    r, hb = rng.uniform(0.02, 0.04), rng.uniform(0.06, 0.13)
    hs, rn, hn = rng.uniform(0.01, 0.04), rng.uniform(0.008, 0.014), rng.uniform(0.01, 0.03)
    z1, z2 = hb + hs, hb + hs + hn
    mesh = _revolve([(0.0, 0.0), (r, 0.0), (r, hb), (rn, z1), (rn, z2), (0.0, z2)])
    body = _cylinder(r, hb, (0.0, 0.0, hb / 2))
    shoulder = _hull(np.vstack([_ring(r, hb), _ring(rn, z1)]))
    neck = _cylinder(rn, hn, (0.0, 0.0, z1 + hn / 2))
    return mesh, [body, shoulder, neck]


def _mug(rng: np.random.Generator) -> Built:
    r, h = rng.uniform(0.03, 0.04), rng.uniform(0.07, 0.11)
    cup = _cylinder(r, h)
    if rng.random() < 0.5:
        return cup, [cup]
    # a solid handle block; overlapping the wall by 3 mm keeps the union one body
    hx = rng.uniform(0.018, 0.028)
    handle = _box((hx, rng.uniform(0.01, 0.015), 0.6 * h), (r + hx / 2 - 0.003, 0.0, 0.0))
    return _union([cup, handle]), [cup, handle]


def _household_box(rng: np.random.Generator) -> Built:
    return _sorted_box(rng, (0.03, 0.08), (0.05, 0.12), (0.08, 0.20))


def _rolling_pin(rng: np.random.Generator) -> Built:
    """Long household cylinders (rolling pin, torch, bottle lying down): 20-36 cm long."""
    m = _cylinder(rng.uniform(0.015, 0.035), rng.uniform(0.20, 0.36))
    return m, [m]


def _long_box(rng: np.random.Generator) -> Built:
    """Long packaging (spaghetti, foil, cling film): 20-36 cm."""
    return _sorted_box(rng, (0.03, 0.06), (0.04, 0.09), (0.20, 0.36))


def _bar(rng: np.random.Generator) -> Built:
    """Flat hardware bars (ruler, level, file): 20-36 cm."""
    return _sorted_box(rng, (0.008, 0.025), (0.02, 0.05), (0.20, 0.36))


def _toy_sphere(rng: np.random.Generator) -> Built:
    m = _sphere(rng.uniform(0.0125, 0.04))
    return m, [m]


def _capsule(rng: np.random.Generator) -> Built:
    m = trimesh.creation.capsule(
        height=rng.uniform(0.02, 0.10), radius=rng.uniform(0.012, 0.03), count=[24, 24]
    )
    return m, [m]


def _cube(rng: np.random.Generator) -> Built:
    a = rng.uniform(0.025, 0.07)
    m = _box((a, a, a))
    return m, [m]


def _combo(rng: np.random.Generator) -> Built:
    """2-3 primitives chained with overlap (snowmen, dumbbells, blocks with knobs)."""
    parts: list[trimesh.Trimesh] = []
    center, prev_r = np.zeros(3), 0.0
    for i in range(int(rng.integers(2, 4))):
        r = rng.uniform(0.012, 0.03)
        if i:
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            center = center + d * 0.75 * (prev_r + r)  # < r1 + r2: volumes overlap
        shape = rng.integers(3)
        if shape == 0:
            parts.append(_sphere(r, center))
        elif shape == 1:
            parts.append(_box((1.6 * r, 1.6 * r, 1.6 * r), center))
        else:
            parts.append(_cylinder(r, 1.6 * r, center))
        prev_r = r
    return _union(parts), parts


def _blob(rng: np.random.Generator) -> Built:
    axes = np.array([rng.uniform(0.03, 0.08), rng.uniform(0.02, 0.05), rng.uniform(0.015, 0.04)])
    m = _hull(_blob_points(rng, axes))
    return m, [m]


def _plush(rng: np.random.Generator) -> Built:
    """Body blob with a head blob on top: soft-looking and non-convex at the neck."""
    body_axes = np.array(
        [rng.uniform(0.03, 0.06), rng.uniform(0.025, 0.04), rng.uniform(0.03, 0.06)]
    )
    head_r = rng.uniform(0.6, 0.9) * body_axes[:2].min()
    body = _hull(_blob_points(rng, body_axes))
    # bumps move the body's top by up to ~35 %; anchoring on the actual top keeps one body
    head_c = np.array([0.0, 0.0, body.vertices[:, 2].max() + 0.3 * head_r])
    head = _hull(_blob_points(rng, np.full(3, head_r)) + head_c)
    return _union([body, head]), [body, head]


def _adv_hull(rng: np.random.Generator) -> Built:
    m = _random_hull(rng, rng.uniform(0.015, 0.04), int(rng.integers(6, 40)))
    return m, [m]


def _adv_union(rng: np.random.Generator) -> Built:
    """EGAD-like: a chain of 2-5 random hulls; more parts = more complex geometry."""
    scale = rng.uniform(0.012, 0.025)
    parts = [_random_hull(rng, scale, int(rng.integers(6, 20)))]
    for _ in range(int(rng.integers(1, 5))):
        # anchor the next hull inside the previous one, towards a random surface vertex
        prev = parts[-1]
        v = prev.vertices[rng.integers(len(prev.vertices))]
        anchor = prev.centroid + 0.7 * (v - prev.centroid)
        parts.append(_random_hull(rng, scale, int(rng.integers(6, 20)), anchor))
    return _union(parts), parts


def _wedge(rng: np.random.Generator) -> Built:
    """Triangular prism with one sharp edge: antipodal grasps across it are poor."""
    b, h, w = rng.uniform(0.03, 0.08), rng.uniform(0.02, 0.07), rng.uniform(0.02, 0.10)
    apex = rng.uniform(-0.3, 1.3) * b
    tri = np.array([[0.0, 0.0], [b, 0.0], [apex, h]])
    pts = np.vstack([np.column_stack([tri[:, 0], np.full(3, y), tri[:, 1]]) for y in (0.0, w)])
    m = _hull(pts)
    return m, [m]


# --- the shapes left on the plate (``CLEARING_CATEGORIES``) -----------------------------------


def _long_bottle(rng: np.random.Generator) -> Built:
    """A bottle 5-8 cm across and 15-25 cm long: body, shoulder, neck (and its cap)."""
    r, length = rng.uniform(0.025, 0.04), rng.uniform(0.15, 0.25)
    rn = rng.uniform(0.3, 0.5) * r
    hb = rng.uniform(0.55, 0.7) * length
    z1 = hb + rng.uniform(0.5, 1.0) * r  # shoulder about as long as the radius
    mesh = _revolve([(0.0, 0.0), (r, 0.0), (r, hb), (rn, z1), (rn, length), (0.0, length)])
    body = _cylinder(r, hb, (0.0, 0.0, hb / 2))
    shoulder = _hull(np.vstack([_ring(r, hb), _ring(rn, z1)]))
    neck = _cylinder(rn, length - z1, (0.0, 0.0, (z1 + length) / 2))
    return mesh, [body, shoulder, neck]


def _long_cylinder(rng: np.random.Generator) -> Built:
    """Thermos, can stack, sauce bottle without a neck: 5-8 cm across, 15-25 cm long."""
    m = _cylinder(rng.uniform(0.025, 0.04), rng.uniform(0.15, 0.25))
    return m, [m]


def _spray(rng: np.random.Generator) -> Built:
    """A spray can or squeeze bottle: a 5-8 cm cylinder and a narrower cap, 15-25 cm long."""
    r, length = rng.uniform(0.025, 0.04), rng.uniform(0.15, 0.25)
    hc, rc = rng.uniform(0.15, 0.25) * length, rng.uniform(0.6, 0.85) * r
    hb = length - hc
    # the cap sinks 1 mm into the body so the union is one body, never a shared face
    mesh = _revolve([(0.0, 0.0), (r, 0.0), (r, hb), (rc, hb), (rc, length), (0.0, length)])
    body = _cylinder(r, hb, (0.0, 0.0, hb / 2))
    cap = _cylinder(rc, hc + 0.001, (0.0, 0.0, hb + hc / 2 - 0.0005))
    return mesh, [body, cap]


def _shell(outer: list[tuple[float, float]], wall: float, base: float, sectors: int) -> Built:
    """An open vessel: the solid of revolution between an outer (r, z) profile (bottom to
    rim, m) and the same profile moved ``wall`` inwards (its floor ``base`` up), with convex
    parts for the physics: a base disc and ``sectors`` wall segments per profile segment (a
    whole-hull part would fill the vessel's inside, the space a finger needs)."""
    out = np.asarray(outer, dtype=float)
    inner = out - [wall, 0.0]
    inner[0, 1] = base  # the inside's floor
    inner[:, 0] = np.maximum(inner[:, 0], 0.0)
    profile = [(0.0, 0.0), *map(tuple, out), *map(tuple, inner[::-1]), (0.0, base)]
    mesh = _revolve(profile)
    parts = [_cylinder(out[0, 0], base, (0.0, 0.0, base / 2))]
    step = 2.0 * np.pi / sectors
    for k in range(sectors):
        # the arcs overlap 10 % so neighbouring segments share volume, not just a face
        t = np.array([k * step - 0.05 * step, (k + 1) * step + 0.05 * step])
        for j in range(len(out) - 1):
            rz = np.vstack([out[j : j + 2], inner[j : j + 2]])  # (4,2) corners in (r, z)
            pts = [(r * np.cos(a), r * np.sin(a), z) for a in t for r, z in rz]
            parts.append(_hull(np.asarray(pts)))
    return mesh, parts


def _bowl(rng: np.random.Generator) -> Built:
    """A bowl 10-18 cm across and 4-8 cm deep with a 3-6 mm wall."""
    rim, depth = rng.uniform(0.05, 0.09), rng.uniform(0.04, 0.08)
    foot = rng.uniform(0.4, 0.6) * rim
    wall = rng.uniform(0.003, 0.006)
    mid = (foot + 0.8 * (rim - foot), 0.5 * depth)  # a rounded side, not a cone
    return _shell([(foot, 0.0), mid, (rim, depth)], wall, wall, sectors=16)


def _cup(rng: np.random.Generator) -> Built:
    """A cup or glass 6-9 cm across and 7-12 cm tall with a 3-5 mm wall, slightly flared."""
    r, h = rng.uniform(0.03, 0.045), rng.uniform(0.07, 0.12)
    wall = rng.uniform(0.003, 0.005)
    return _shell([(r * rng.uniform(0.8, 1.0), 0.0), (r, h)], wall, wall, sectors=12)


def _large_flat_box(rng: np.random.Generator) -> Built:
    """Flat packaging (a pizza-style or document box): 1.5-4 cm thin, up to the hand's
    10 cm span across, 12-25 cm long."""
    return _sorted_box(rng, (0.015, 0.04), (0.06, 0.10), (0.12, 0.25))


def _tile(rng: np.random.Generator) -> Built:
    """A square-ish flat box (a CD case, a tile): 1-3 cm thin, 6-10 cm on a side."""
    a = rng.uniform(0.06, 0.10)
    return _sorted_box(rng, (0.01, 0.03), (a, a), (a, 1.3 * a))


def _scan_noise(rng: np.random.Generator, mesh: trimesh.Trimesh, amp: float) -> trimesh.Trimesh:
    """``mesh`` (star-shaped about its centroid) remeshed to ~4 mm edges and moved radially by
    smooth bumps (up to ~8 % of the radius) plus ``amp`` (m) of per-vertex noise: the lumpy,
    grainy surface of a scan. Radial moves of a star-shaped mesh keep it watertight."""
    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=0.004)
    c = v.mean(axis=0)
    d = v - c
    r = np.linalg.norm(d, axis=1, keepdims=True)
    u = d / r
    lobes = rng.normal(size=(3, 3))
    lobes /= np.linalg.norm(lobes, axis=1, keepdims=True)
    bump = (rng.uniform(0.02, 0.08, 3) * np.cos((u @ lobes.T) * rng.uniform(1, 3, 3))).sum(1)
    scale = 1.0 + bump[:, None] + rng.normal(scale=amp, size=(len(v), 1)) / r
    return trimesh.Trimesh(c + d * scale, f, process=True)


def _scanned_lump(rng: np.random.Generator) -> Built:
    """A scanned fruit, stone or stuffed shape: a noisy ellipsoid 4-12 cm long."""
    m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    m.apply_scale([rng.uniform(0.02, 0.06), rng.uniform(0.02, 0.045), rng.uniform(0.015, 0.04)])
    m = _scan_noise(rng, m, rng.uniform(0.0003, 0.0012))
    return m, [m.convex_hull]


def _scanned_box(rng: np.random.Generator) -> Built:
    """A scanned carton or block, bent and tapered: 5-15 cm long, noisy surface."""
    m = _box((rng.uniform(0.02, 0.06), rng.uniform(0.04, 0.09), rng.uniform(0.05, 0.15)))
    m = _scan_noise(rng, m, rng.uniform(0.0003, 0.0012))
    v = m.vertices.copy()
    # a small taper (one end narrower) and bend (the long axis curves): crushed packaging
    v[:, :2] *= 1.0 + rng.uniform(-0.15, 0.15) * v[:, 2:3] / max(np.ptp(v[:, 2]), 1e-9)
    v[:, 0] += rng.uniform(-1.0, 1.0) * v[:, 2] ** 2
    m = trimesh.Trimesh(v, m.faces, process=True)
    return m, [m.convex_hull]


def _scanned_can(rng: np.random.Generator) -> Built:
    """A scanned can, jar or tub: a noisy cylinder 4-10 cm across, 4-14 cm tall."""
    m = _cylinder(rng.uniform(0.02, 0.05), rng.uniform(0.04, 0.14), sections=24)
    m = _scan_noise(rng, m, rng.uniform(0.0003, 0.0012))
    return m, [m.convex_hull]


KINDS: dict[str, dict[str, Callable[[np.random.Generator], Built]]] = {
    "hardware": {"rod": _rod, "l_bracket": _l_bracket, "nut": _nut, "bolt": _bolt, "bar": _bar},
    "snack": {
        "box": _snack_box,
        "can": _can,
        "flat_box": _flat_box,
        "tube": _tube,
        "long_box": _long_box,
    },
    "household": {
        "bottle": _bottle,
        "mug": _mug,
        "box": _household_box,
        "rolling_pin": _rolling_pin,
    },
    "toy": {"sphere": _toy_sphere, "capsule": _capsule, "cube": _cube, "combo": _combo},
    "ragdoll": {"blob": _blob, "plush": _plush},
    "adversarial": {"hull": _adv_hull, "union": _adv_union, "wedge": _wedge},
    "bottle": {"bottle": _long_bottle, "cylinder": _long_cylinder, "spray": _spray},
    "open": {"bowl": _bowl, "cup": _cup},
    "flat": {"box": _large_flat_box, "tile": _tile},
    "scanned": {"lump": _scanned_lump, "box": _scanned_box, "can": _scanned_can},
}


def _finish(
    mesh: trimesh.Trimesh,
    parts: list[trimesh.Trimesh],
    size_range: tuple[float, float] | None,
    mass_body: trimesh.Trimesh | None = None,
) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    """Clamp the largest extent into ``size_range`` (m) and put the origin at the centre of mass.

    ``mass_body`` (default ``mesh``) gives the centre of mass; pass the hull for open surfaces,
    whose own centre of mass is undefined.
    """
    if size_range is not None:
        ext = float(mesh.extents.max())
        s = float(np.clip(ext, *size_range)) / ext
        if s != 1.0:
            for m in {id(x): x for x in (mesh, *parts, mass_body) if x is not None}.values():
                m.apply_scale(s)
    com = (mesh if mass_body is None else mass_body).center_mass.copy()
    for m in {id(x): x for x in (mesh, *parts, mass_body) if x is not None}.values():
        m.apply_translation(-com)
    return mesh, parts


def make_object(
    rng: np.random.Generator, category: str | None = None, kind: str | None = None
) -> SimObject:
    """Generate one procedural object.

    Args:
        rng: source of all randomness; the same state gives the same object.
        category: one of ``ALL_CATEGORIES``; ``None`` picks one of ``CATEGORIES`` uniformly
            (the default mix predates ``CLEARING_CATEGORIES`` and keeps its draws).
        kind: a shape within the category (keys of ``KINDS[category]``); ``None`` picks one.

    Returns:
        A ``SimObject`` with a watertight mesh (largest extent ``MIN_SIZE..MAX_SIZE`` m) centred
        on its centre of mass, mass from a category density, friction in 0.5..1.0.
    """
    if category is None:
        category = CATEGORIES[int(rng.integers(len(CATEGORIES)))]
    if category not in KINDS:
        raise ValueError(f"unknown category {category!r}; expected one of {ALL_CATEGORIES}")
    kinds = KINDS[category]
    if kind is None:
        kind = sorted(kinds)[int(rng.integers(len(kinds)))]
    if kind not in kinds:
        raise ValueError(f"unknown kind {kind!r} for {category!r}; expected one of {sorted(kinds)}")
    mesh, parts = _finish(*kinds[kind](rng), (MIN_SIZE, MAX_SIZE))
    density = rng.uniform(*_DENSITY[category])
    return SimObject(
        mesh=mesh,
        name=f"{category}-{kind}",
        category=category,
        mass=float(density * mesh.volume),
        friction=float(rng.uniform(0.5, 1.0)),
        # a convex shape is its own part; copy it so moving one never moves the other
        convex_parts=[p.copy() if p is mesh else p for p in parts],
    )


# ---------------------------------------------------------------------------------------------
# resting poses


def _align_to_down(n: np.ndarray) -> np.ndarray:
    """(K,3) unit normals -> (K,3,3) rotations taking each normal to -z (Rodrigues)."""
    down = np.array([0.0, 0.0, -1.0])
    v = np.cross(n, down)
    c = n @ down
    vx = np.zeros((len(n), 3, 3))
    vx[:, 0, 1], vx[:, 0, 2], vx[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    vx -= vx.transpose(0, 2, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(c > -1.0 + 1e-9, 1.0 / (1.0 + c), 0.0)
    rot = np.eye(3) + vx + (vx @ vx) * k[:, None, None]
    flip = c <= -1.0 + 1e-9  # normal already +z: turn upside down about x
    rot[flip] = np.diag([1.0, -1.0, -1.0])
    return rot


def stable_poses(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Statically stable resting orientations of a rigid mesh on a horizontal plane.

    A hull facet is stable when the centre of mass projects inside it. Each is weighted by the
    solid angle it subtends from the centre of mass, the quasi-static probability of landing on
    it when dropped (the same model as ``trimesh.poses.compute_stable_poses``, vectorised and
    without its sampling, so it costs ~1 ms).

    Args:
        mesh: watertight mesh (m).

    Returns:
        rotations (K,3,3) float64 putting each stable facet face-down (normal to -z; rotate
        about the centre of mass, then lift so the lowest point is at z = 0), and
        probabilities (K,) summing to 1, most likely first.
    """
    hull = mesh.convex_hull
    com = mesh.center_mass
    tri = hull.triangles - com  # (F,3,3), apex of every solid angle at the origin
    n = hull.face_normals
    # coplanar hull faces share a normal; a rounding split only drops part of a facet's weight
    _, group = np.unique(np.round(n, 4), axis=0, return_inverse=True)
    group = group.reshape(-1)
    # projection of the COM onto each face plane, then barycentric inside-test
    dist = np.einsum("ij,ij->i", tri[:, 0], n)
    p = dist[:, None] * n
    e0, e1, ep = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], p - tri[:, 0]
    d00, d01, d11 = (e0 * e0).sum(1), (e0 * e1).sum(1), (e1 * e1).sum(1)
    d20, d21 = (ep * e0).sum(1), (ep * e1).sum(1)
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    inside = (v >= -1e-6) & (w >= -1e-6) & (v + w <= 1 + 1e-6)
    # solid angle of each triangle (Van Oosterom & Strackee)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
    dd = la * lb * lc + (a * b).sum(1) * lc + (a * c).sum(1) * lb + (b * c).sum(1) * la
    omega = 2.0 * np.arctan2(num, dd)
    n_groups = int(group.max()) + 1
    weight = np.bincount(group, weights=omega, minlength=n_groups)
    stable = np.bincount(group, weights=inside.astype(float), minlength=n_groups) > 0
    normal = np.zeros((n_groups, 3))
    np.add.at(normal, group, n * hull.area_faces[:, None])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    idx = np.flatnonzero(stable)
    idx = idx[np.argsort(-weight[idx], kind="stable")]
    prob = weight[idx] / weight[idx].sum()
    return _align_to_down(normal[idx]), prob


# ---------------------------------------------------------------------------------------------
# loading

_MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")


def _resolve(uri: str, base: Path) -> Path:
    """Resolve a URDF mesh filename (relative, ``file://`` or ``package://``) against ``base``."""
    for prefix in ("file://", "package://"):
        if uri.startswith(prefix):
            uri = uri[len(prefix) :]
    path = Path(uri)
    if path.is_absolute() and path.exists():
        return path
    # package://pkg/meshes/x.obj: try every suffix of the path from the URDF's folder upwards
    parts = path.parts
    for folder in (base, *base.parents):
        for i in range(len(parts)):
            candidate = folder.joinpath(*parts[i:])
            if candidate.exists():
                return candidate
    raise FileNotFoundError(f"mesh {uri!r} referenced from {base} not found")


def _origin(elem: ET.Element | None) -> np.ndarray:
    """4x4 transform of a URDF ``<origin xyz rpy>`` (m, rad); identity when absent."""
    t = np.eye(4)
    if elem is None:
        return t
    xyz = [float(x) for x in elem.get("xyz", "0 0 0").split()]
    rpy = [float(x) for x in elem.get("rpy", "0 0 0").split()]
    t[:3, :3] = trimesh.transformations.euler_matrix(*rpy, axes="sxyz")[:3, :3]
    t[:3, 3] = xyz
    return t


def _load_mesh(path: Path) -> trimesh.Trimesh:
    mesh = trimesh.load(path, force="mesh", process=True)
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{path} holds no triangle mesh")
    return mesh


def _urdf_geometry(path: Path) -> tuple[trimesh.Trimesh, float | None, list[Path]]:
    """Collision geometry of the first link with any, its URDF mass, and the mesh files used.

    Joints are not followed: object URDFs have one link, and a multi-link one is not a rigid
    object anyway.
    """
    root = ET.parse(path).getroot()
    for link in root.iter("link"):
        pieces: list[trimesh.Trimesh] = []
        used: list[Path] = []
        for col in link.findall("collision"):
            geom = col.find("geometry")
            if geom is None:
                continue
            m = _urdf_shape(geom, path.parent, used)
            if m is not None:
                m.apply_transform(_origin(col.find("origin")))
                pieces.append(m)
        if pieces:
            mass_el = link.find("inertial/mass")
            mass = float(mass_el.get("value")) if mass_el is not None else None
            mesh = pieces[0] if len(pieces) == 1 else trimesh.util.concatenate(pieces)
            return mesh, mass, used
    raise ValueError(f"{path}: no link with collision geometry")


def _urdf_shape(geom: ET.Element, base: Path, used: list[Path]) -> trimesh.Trimesh | None:
    """One URDF ``<geometry>`` child as a mesh (m), or None for unknown shapes."""
    if (el := geom.find("mesh")) is not None:
        file = _resolve(el.get("filename", ""), base)
        used.append(file.resolve())
        m = _load_mesh(file)
        scale = np.broadcast_to([float(s) for s in el.get("scale", "1").split()], 3)
        m.apply_transform(np.diag([*scale, 1.0]))
        return m
    if (el := geom.find("box")) is not None:
        return _box(tuple(float(s) for s in el.get("size", "0 0 0").split()))
    if (el := geom.find("cylinder")) is not None:
        return _cylinder(float(el.get("radius")), float(el.get("length")))
    if (el := geom.find("sphere")) is not None:
        return _sphere(float(el.get("radius")))
    return None


#: unit scales tried, in order, for a file whose largest extent is beyond the size range
#: (CAD exports are in millimetres more often than in centimetres)
_FILE_UNITS = (1e-3, 1e-2)
_MIN_HULL_VOLUME = 1e-9  # m^3 (1 mm^3): below it a mesh is flat or degenerate, not a solid
_MAX_PARTS = 32  # convex pieces a loaded object may bring to the physics (each is a geom)


def load_objects(
    folder: str | Path,
    density: float = 500.0,
    friction: float = 0.8,
    size_range: tuple[float, float] | None = (MIN_SIZE, 0.36),
    skipped: list[tuple[Path, str]] | None = None,
) -> list[SimObject]:
    """Load every ``*.urdf`` and mesh file (``*.obj``, ``*.stl``, ``*.ply``, ``*.off``, ``*.glb``,
    ``*.gltf``) under ``folder`` (recursively).

    Mesh files referenced by a URDF are loaded through it (collision geometry, ``scale``,
    ``<origin>``) and not again on their own. Files are taken in sorted path order. A file
    that cannot be an object (unreadable, no triangles, a missing mesh reference, flat or
    degenerate: no volume) is skipped and reported in ``skipped``.

    Args:
        folder: directory to scan.
        density: kg/m^3, for the mass when a URDF gives none.
        friction: friction coefficient given to every object.
        size_range: (min, max) largest extent (m). A mesh larger than max is read in
            millimetres, else centimetres, if that puts it in the range (a 60-unit box is
            6 cm); any other mesh outside the range is scaled uniformly into it. ``None``
            keeps the file's scale.
        skipped: if given, (path, reason) of every file skipped is appended.

    Returns:
        One ``SimObject`` per usable file, category ``"loaded"``, named by file stem (by its
        path under ``folder`` without the suffix where stems repeat, as in a YCB tree of
        ``*/google_16k/textured.obj``), centred on its centre of mass. Non-watertight meshes
        keep their surface but take mass from their hull.
    """
    folder = Path(folder)
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    objects: list[SimObject] = []
    used: set[Path] = set()
    geometry: dict[Path, tuple[trimesh.Trimesh, float | None]] = {}
    for p in (p for p in files if p.suffix.lower() == ".urdf"):
        try:
            mesh, mass, refs = _urdf_geometry(p)
            used.update(refs)
            geometry[p] = (mesh, mass)
        except (ValueError, OSError, ET.ParseError) as exc:
            if skipped is not None:
                skipped.append((p, str(exc)))
    meshes = [p for p in files if p.suffix.lower() in _MESH_SUFFIXES and p.resolve() not in used]
    name = _names(folder, [*geometry, *meshes])
    for p in [*geometry, *meshes]:
        try:
            mesh, mass = geometry[p] if p in geometry else (_load_mesh(p), None)
            objects.append(_loaded(mesh, name[p], mass, density, friction, size_range))
        except (ValueError, OSError) as exc:
            if skipped is not None:
                skipped.append((p, str(exc)))
    return objects


def _names(folder: Path, files: list[Path]) -> dict[Path, str]:
    """Object name per file: its stem; where stems repeat, its path under ``folder`` without
    the suffix; where even those repeat (``a.obj`` beside ``a.stl``), with it."""
    rel = {p: p.relative_to(folder).as_posix() for p in files}
    bare = {p: r[: len(r) - len(p.suffix)] for p, r in rel.items()}
    stems, bares = Counter(p.stem for p in files), Counter(bare.values())
    return {
        p: p.stem if stems[p.stem] == 1 else (bare[p] if bares[bare[p]] == 1 else rel[p])
        for p in files
    }


def _collision_parts(mesh: trimesh.Trimesh, hull: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """Convex collision parts of a loaded mesh: each connected piece's own convex parts (its
    hull, or a V-HACD decomposition when it is markedly non-convex: a ring, a mug), or the
    mesh's one hull for a scan's cloud of fragments (more than ``_MAX_PARTS`` pieces)."""
    pieces = [p for p in mesh.split(only_watertight=False) if len(p.faces) >= 4]
    pieces = [p for p in pieces if _is_solid(p.convex_hull)]
    if not 1 <= len(pieces) <= _MAX_PARTS:
        return [hull]
    parts = [part for p in pieces for part in convex_parts(p)]
    # a decomposition file's pieces are already convex; past the budget keep one hull each
    return parts if len(parts) <= 2 * _MAX_PARTS else [p.convex_hull for p in pieces]


def _is_solid(hull: trimesh.Trimesh) -> bool:
    """A convex hull with volume: not flat, not a line, not a point."""
    return bool(hull.is_volume) and hull.volume >= _MIN_HULL_VOLUME


def _file_unit(extent: float, size_range: tuple[float, float] | None) -> float:
    """Scale (m per file unit) for a mesh whose largest extent is ``extent`` file units."""
    if size_range is not None and extent > size_range[1]:
        for unit in _FILE_UNITS:
            if size_range[0] <= extent * unit <= size_range[1]:
                return unit
    return 1.0


def _clean(mesh: trimesh.Trimesh) -> None:
    """Drop repeated and zero-area faces, weld coincident vertices and make the winding
    consistent and outward, in place. Exported and scanned meshes often repeat faces or flip
    some: the surface looks the same, but it is no longer watertight and its volume, mass and
    centre of mass are wrong (a box with repeated faces was split into 11 V-HACD parts)."""
    mesh.update_faces(mesh.unique_faces())
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    mesh.merge_vertices()
    trimesh.repair.fix_normals(mesh)


def _loaded(
    mesh: trimesh.Trimesh,
    name: str,
    mass: float | None,
    density: float,
    friction: float,
    size_range: tuple[float, float] | None,
) -> SimObject:
    if not np.isfinite(mesh.vertices).all():
        raise ValueError("has non-finite vertices")
    _clean(mesh)
    unit = _file_unit(float(mesh.extents.max()), size_range)
    if unit != 1.0:
        mesh.apply_scale(unit)  # the caller's freshly loaded mesh
    hull = mesh.convex_hull
    if not _is_solid(hull):
        raise ValueError("has no volume (flat or degenerate): it cannot be simulated as a solid")
    # an open surface has no volume or centre of mass of its own; its hull stands in
    body = mesh if mesh.is_volume else hull
    mesh, parts = _finish(mesh, _collision_parts(mesh, hull), size_range, mass_body=body)
    return SimObject(
        mesh=mesh,
        name=name,
        category="loaded",
        mass=float(mass) if mass is not None else float(density * body.volume),
        friction=float(friction),
        convex_parts=parts,
    )
