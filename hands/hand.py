"""The runtime hand: postures per grasp type and width, posed collision geometry, actuator map.

Conventions (docs/design.md §4):

* Wrist frame: origin at the arm flange face, +z from the wrist toward the fingertips, +x the
  palm normal (fingers curl toward +x), +y = z × x (the thumb's side of the palm).
* Grasp frame (GraspNet): origin = the grasp point t on the observed surface, x = approach
  (into the object), y = closing direction, z = x × y. **The thumb (the type's first finger)
  sits on the -y side, the opposing fingers on +y**: y points from the thumb toward the fingers.
  The type's contacts (thumb contact and the mean of the opposing fingers' contacts, at the
  type's wrap level) lie at x = depth, z = 0, y = ∓(width + clearance)/2 in the pre-shape.

Arrays: q (K, J) rad (m for prismatic joints) in ``joint_names`` order; positions in metres in
the wrist frame; float32 out, float64 inside.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import kinematics as kin
from .profile import HandProfile, load_profile, shipped_profiles
from .taxonomy import GraspType, grasp_types, type_index

#: Sphere-cover tolerance: no sphere point lies farther than this outside the hand (m).
COVER_TOLERANCE = 0.0019
_TABLE_SIZE = 401  # samples of the opening parameter per type; interpolation error << 0.1 mm
#: Top-down clearance model (see ``Hand._build_clearance``): the object's top surface lies this
#: far (m) above the grasp point's level x = 0 at most, i.e. the hand must stay at x <= -TOP_GAP
#: over the object's footprint |y| <= width/2, and the palm everywhere.
TOP_GAP = 0.005
#: Safety margin (m) on the largest feasible depth, for table interpolation and sampling.
DEPTH_MARGIN = 0.001
_N_ROLL = 60  # roll angles about the closing line tried per candidate (6 degrees apart)
_ROLL_STEP = 2.0 * math.pi / _N_ROLL
_DEPTH_CAP = 0.06  # depth (m) beyond which more clearance earns nothing: then prefer the tilt
_N_TUCK = 7  # postures tried for the fingers outside a type's set (open .. fully curled)
_WIDTH_STEP = 0.001  # object-width step (m) of the per-type pre-shape table
_N_SPLIT = 29  # thumb / finger opening samples of the candidate pre-shapes (a grid)
_N_SPLIT_FAN = 15  # thumb / finger opening samples of the fanned candidates (a coarser grid)
_FANS = (-0.2, 0.1, 0.2, 0.3, 0.4, 0.5)  # fans of the fanned candidates (see _split_posture)
#: object width (m) from which the refinement may turn the thumb rotation away from the
#: type's declared value: narrower objects keep it (it defines the type), wide openings are
#: where the declared rotation leaves the thumb leaning over the object
_YAW_MIN_WIDTH = 0.05
#: cached pre-shape tables (see ``Hand.table_cache_path``); bump the version when the search
#: changes in a way its settings do not show
CACHE_DIR = Path(__file__).resolve().parent / "cache"
_TABLE_VERSION = "preshape-4"
_TABLE_FIELDS = ("w0", "q", "mid", "R", "apk", "roll", "depth", "tuck")
#: compass-search steps (thumb rotation rad, openings) of the per-entry refinement, in order
_REFINE_STEPS = ((0.1, 0.06),) * 2 + ((0.05, 0.03),) * 2 + ((0.025, 0.015),) * 2
_YAW_COST = 0.01  # score cost (m of depth) per rad of thumb rotation away from the declared
_MAX_EXTRA = 0.02  # the pre-shape may open up to this much (m) wider than width + clearance
_N_EXTRA = 3  # object widths each candidate is evaluated at (ap - clearance - 0 .. _MAX_EXTRA)
_SAMPLE = 0.0025  # spacing (m) of the samples along capsule axes / across box mid-planes


@dataclass
class GraspConfiguration:
    """Postures and wrist placement of K grasps (see the module docstring for the frames).

    Attributes:
        q_preshape: (K, J) rad, the type's pre-shape opened to width + clearance (or wider, see
            ``grasp_configuration``): its fingers, each opened on its own, and from
            ``_YAW_MIN_WIDTH`` on possibly its thumb rotation turned, as the table chose.
        q_grasp: (K, J) rad, the closing posture (aimed ``closing_overlap`` below the width,
            i.e. closed past contact, for a force-limited controller or the simulator).
        wrist_in_grasp: (K, 4, 4) the wrist frame expressed in the grasp frame.
        feasible: (K,) bool, width + clearance lies within what the type can open / close to
            **and** the pre-shaped hand, rolled about the closing line to its best angle, keeps
            clear of a flat-topped object of that width at that depth: nothing but the contact
            fingers' pads within the slab |y| <= width/2, x in [-TOP_GAP, depth] (grasp frame),
            and the palm, the wrist and the tucked unused fingers at x <= -TOP_GAP. A False from
            the second part is a grasp no flat-topped object admits; on curved objects the
            planner's collision check still decides the rest.
        max_depth: (K,) m, the deepest contact depth (x) at which that clearance holds for this
            type and width (minus a 1 mm margin); -inf where the width itself is infeasible.
        roll: (K,) rad, the chosen rotation of the hand about the closing line (grasp y), from
            the reference orientation in which the wrist +z axis lies in the grasp x-y plane
            with positive x.
    """

    q_preshape: np.ndarray
    q_grasp: np.ndarray
    wrist_in_grasp: np.ndarray
    feasible: np.ndarray
    max_depth: np.ndarray | None = None
    roll: np.ndarray | None = None


def _capsule_spheres(a: np.ndarray, b: np.ndarray, r: float, tol: float):
    """Spheres (n, 3) centres on the segment a-b (m) and their radius covering the capsule.

    Radius r + tol and spacing 2·sqrt((r+tol)² - r²): every capsule point lies within reach of a
    neighbouring centre, and the sphere pokes at most tol beyond the capsule surface.
    """
    R = r + tol
    step = 2.0 * math.sqrt(R * R - r * r)
    n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return a + t * (b - a), R


def _box_spheres(center: np.ndarray, R_box: np.ndarray, half: np.ndarray, tol: float):
    """Spheres covering a box: a grid on its mid-plane across the thinnest axis (boundary nodes
    included), radius h + tol (h = the thinnest half extent). Returns centres (n, 3) in the link
    frame and the radius.

    Covers the box, and also everything within h of the mid-plane rectangle (the box with its
    rims rounded at radius h); it stays within tol of that rounded box, so a box whose rims are
    rounded by capsules (as the shipped palms are) is covered within tol. A bare box's side
    faces are exceeded by up to the sphere radius.
    """
    thin = int(np.argmin(half))
    h = float(half[thin])
    R = h + tol
    rho = math.sqrt(R * R - h * h)  # in-plane reach of one sphere over the full thickness
    axes = [i for i in range(3) if i != thin]
    grids = []
    for i in axes:
        n = max(1, math.ceil(2.0 * half[i] / (rho * math.sqrt(2.0))))
        grids.append(np.linspace(-half[i], half[i], n + 1))
    gu, gv = np.meshgrid(*grids, indexing="ij")
    local = np.zeros((gu.size, 3))
    local[:, axes[0]], local[:, axes[1]] = gu.ravel(), gv.ravel()
    return center + local @ R_box.T, R


def _covered_by_box(a, b, r, center, R_box, half) -> bool:
    """True when a capsule lies within the rounded box its link's box cover already covers."""
    thin = int(np.argmin(half))
    h = half[thin]
    for p in (a, b):
        lp = R_box.T @ (p - center)
        if abs(lp[thin]) > 1e-9 or np.any(np.abs(lp) > half + 1e-9):
            return False
    return r <= h + 1e-12


class Hand:
    """A hand built from its profile; every array method is batched over K postures."""

    def __init__(self, profile: HandProfile, use_cache: bool = True):
        """``use_cache``: load the pre-shape table from ``table_cache_path`` when it matches the
        profile (else, or when False, build it: about 17 s for the Inspire)."""
        self.profile = profile
        self._use_cache = use_cache
        self.name = profile.name
        self.chain = kin.chain_of(profile)
        ch = self.chain
        self.joint_names: list[str] = list(ch.joint_names)
        self.link_names: list[str] = list(ch.link_names)
        self.actuator_names: list[str] = [a.name for a in profile.actuators]
        self.grasp_types: list[GraspType] = grasp_types(profile)
        self.min_width, self.max_width = (float(w) for w in profile.width_range)
        self.clearance = float(profile.clearance)
        self._build_geometry()
        self._build_sphere_cover()
        self._build_types()

    # ------------------------------------------------------------------ geometry
    def _build_geometry(self) -> None:
        li = {n: i for i, n in enumerate(self.link_names)}
        cl, ca, cb, cr, bl, bc, bR, bh = [], [], [], [], [], [], [], []
        for ln in self.profile.links:
            for c in ln.capsules:
                cl.append(li[ln.name])
                ca.append(c.a)
                cb.append(c.b)
                cr.append(c.radius)
            for b in ln.boxes:
                bl.append(li[ln.name])
                bc.append(b.center)
                bR.append(kin.rpy_matrix(np.array(b.rpy)))
                bh.append(b.half_extents)
        self._cap_link = np.array(cl, int)
        self._cap_a = np.array(ca, np.float64).reshape(-1, 3)
        self._cap_b = np.array(cb, np.float64).reshape(-1, 3)
        self._cap_r = np.array(cr, np.float64)
        self._box_link = np.array(bl, int)
        self._box_c = np.array(bc, np.float64).reshape(-1, 3)
        self._box_R = np.array(bR, np.float64).reshape(-1, 3, 3)
        self._box_h = np.array(bh, np.float64).reshape(-1, 3)

    def _build_sphere_cover(self, tol: float = COVER_TOLERANCE) -> None:
        links, centers, radii = [], [], []
        for k in range(len(self._box_link)):
            c, R = _box_spheres(self._box_c[k], self._box_R[k], self._box_h[k], tol)
            links += [self._box_link[k]] * len(c)
            centers.append(c)
            radii += [R] * len(c)
        for k in range(len(self._cap_link)):
            lk = self._cap_link[k]
            a, b, r = self._cap_a[k], self._cap_b[k], self._cap_r[k]
            if any(
                self._box_link[m] == lk
                and _covered_by_box(a, b, r, self._box_c[m], self._box_R[m], self._box_h[m])
                for m in range(len(self._box_link))
            ):
                continue  # a rounded rim of a box: the box's spheres already hold it
            c, R = _capsule_spheres(a, b, r, tol)
            links += [lk] * len(c)
            centers.append(c)
            radii += [R] * len(c)
        links_a = np.array(links, int)
        cen = np.concatenate(centers) if centers else np.zeros((0, 3))
        rad = np.array(radii, np.float64)
        # A revolute child's frame origin is fixed in its parent: a sphere there duplicates the
        # parent's sphere at the joint, so keep only the larger of the two.
        keep = np.ones(len(rad), bool)
        ch = self.chain
        for s in range(len(rad)):
            lk = links_a[s]
            if ch.joint[lk] < 0 or ch.prismatic[lk] or np.linalg.norm(cen[s]) > 1e-9:
                continue
            xyz = ch.origin[lk][:3, 3]
            for t in np.flatnonzero((links_a == ch.parent[lk]) & keep):
                if np.linalg.norm(cen[t] - xyz) < 1e-9:
                    keep[t if rad[t] <= rad[s] else s] = False
                    break
        self._sph_link, self._sph_c, self._sph_r = links_a[keep], cen[keep], rad[keep]

    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """(K, J) joints -> (K, L, 4, 4) float32 link frames in the wrist frame."""
        return kin.forward_kinematics(self.chain, q).astype(np.float32)

    @staticmethod
    def _groups(link: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """(link, indices) of the points on each link, so posing is one matmul per link."""
        return [(int(lk), np.flatnonzero(link == lk)) for lk in np.unique(link)]

    def _points(self, T: np.ndarray, link: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Link-frame points p (N, 3) on links ``link`` (N,), posed by T (K, L, 4, 4): (K, N, 3)."""
        out = np.empty((T.shape[0], len(p), 3))
        for lk, idx in self._groups(link):
            out[:, idx] = p[idx] @ np.swapaxes(T[:, lk, :3, :3], 1, 2) + T[:, lk, None, :3, 3]
        return out

    def capsules(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Posed capsules: segment ends a, b (K, Nc, 3) m in the wrist frame, radius (Nc,) m."""
        return self._capsules(kin.forward_kinematics(self.chain, q))

    def boxes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Posed boxes: centre (K, Nb, 3) m, rotation (K, Nb, 3, 3) (columns = box axes in the
        wrist frame), half extents (Nb, 3) m."""
        return self._boxes(kin.forward_kinematics(self.chain, q))

    def primitives(self, q: np.ndarray) -> tuple[np.ndarray, ...]:
        """``capsules(q) + boxes(q)`` from one forward-kinematics pass: a, b, radius, centre,
        rotation, half extents."""
        T = kin.forward_kinematics(self.chain, q)
        return self._capsules(T) + self._boxes(T)

    def _capsules(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a = self._points(T, self._cap_link, self._cap_a)
        b = self._points(T, self._cap_link, self._cap_b)
        return a.astype(np.float32), b.astype(np.float32), self._cap_r.astype(np.float32)

    def _boxes(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self._points(T, self._box_link, self._box_c)
        R = T[:, self._box_link, :3, :3] @ self._box_R
        return c.astype(np.float32), R.astype(np.float32), self._box_h.astype(np.float32)

    def sphere_cover(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Conservative sphere set: centres (K, S, 3) m in the wrist frame, radii (S,) m.

        Every point of every capsule and box lies inside some sphere, and no sphere point lies
        more than ``COVER_TOLERANCE`` (1.9 mm) outside the union of the primitives (for boxes
        with rounded rims, as shipped; see ``_box_spheres``). Radii do not depend on q.
        """
        T = kin.forward_kinematics(self.chain, q)
        c = self._points(T, self._sph_link, self._sph_c)
        return c.astype(np.float32), self._sph_r.astype(np.float32)

    # ------------------------------------------------------------------ actuators
    def joints_to_actuators(self, q: np.ndarray) -> np.ndarray:
        """(K, J) rad -> (K, n_act) device units in ``actuator_names`` order (Inspire 0..1000,
        1000 = open)."""
        return kin.joints_to_actuators(self.chain, q)

    def actuators_to_joints(self, u: np.ndarray) -> np.ndarray:
        """(K, n_act) device units -> (K, J) rad, couplings applied."""
        return kin.actuators_to_joints(self.chain, u)

    # ------------------------------------------------------------------ grasp types
    def type_index(self, t: str | int) -> int:
        """Index of a grasp type by name or index (UnknownGraspTypeError if unknown)."""
        if isinstance(t, np.integer):
            t = int(t)
        return type_index(self.grasp_types, t)

    def _build_types(self) -> None:
        """Per type: the closed posture, the opening direction, the contact descriptors, and the
        dense table aperture(s) of the opening parameter s in [0, 1]."""
        ch, p = self.chain, self.profile
        li = {n: i for i, n in enumerate(self.link_names)}
        ji = {n: i for i, n in enumerate(self.joint_names)}
        fingers = {f.name: f for f in p.fingers}
        link_joint = {j.child: ji[j.name] for j in p.joints}
        C, J = len(self.grasp_types), len(self.joint_names)
        F = max(len(g.opposing) for g in self.grasp_types)
        base = np.tile(ch.closed, (C, 1))  # fingers outside the set stay curled
        delta = np.zeros((C, J))
        t_link = np.zeros(C, int)
        t_pt = np.zeros((C, 3))
        t_pad = np.zeros(C)
        f_link = np.zeros((C, F), int)
        f_pt = np.zeros((C, F, 3))
        f_w = np.zeros((C, F))
        f_pad = np.zeros(C)
        rot = ji.get(p.thumb_rotation_joint) if p.thumb_rotation_joint else None
        unused = np.zeros((C, J), bool)  # actuated joints of the fingers outside each type's set
        for c, g in enumerate(self.grasp_types):
            for f in p.fingers:
                if f.name in g.fingers:
                    continue
                for ln in f.links:
                    j = link_joint.get(ln)
                    if j is not None and ch.actuated[j] and j != rot:
                        unused[c, j] = True
        self._unused = unused
        for c, (g, spec) in enumerate(zip(self.grasp_types, p.grasp_types, strict=True)):
            for fn in g.fingers:
                for ln in fingers[fn].links:
                    j = link_joint.get(ln)
                    if j is None or not ch.actuated[j] or j == rot:
                        continue
                    lo = spec.closed.get(self.joint_names[j], ch.closed[j])
                    hi = spec.open.get(self.joint_names[j], ch.open[j])
                    base[c, j], delta[c, j] = lo, hi - lo
            if rot is not None:
                base[c, rot] = g.thumb_rotation if g.thumb_rotation is not None else ch.open[rot]
            tc = fingers[g.thumb].contacts[g.wrap]
            t_link[c], t_pt[c], t_pad[c] = li[tc.link], tc.point, tc.pad
            for k, fn in enumerate(g.opposing):
                fc = fingers[fn].contacts[g.wrap]
                f_link[c, k], f_pt[c, k], f_w[c, k] = li[fc.link], fc.point, 1.0 / len(g.opposing)
                f_pad[c] += fc.pad / len(g.opposing)
        self._base, self._delta = base, delta
        self._t_link, self._t_pt, self._t_pad = t_link, t_pt, t_pad
        self._f_link, self._f_pt, self._f_w, self._f_pad = f_link, f_pt, f_w, f_pad
        a = np.array([g.approach_angle for g in self.grasp_types])
        self._approach = np.stack([np.sin(a), np.zeros(C), np.cos(a)], 1)  # wrist frame

        s = np.linspace(0.0, 1.0, _TABLE_SIZE)
        cc = np.repeat(np.arange(C), len(s))
        ss = np.tile(s, C)
        ap = self._aperture(self._posture(cc, ss), cc).reshape(C, len(s))
        # Keep the monotone branch that ends at the widest opening: below it the fingers would
        # sweep past the thumb and the width -> posture map would not be one-to-one.
        lo = np.zeros(C, int)
        for c in range(C):
            hi = int(np.argmax(ap[c]))
            k = hi
            while k > 0 and ap[c, k - 1] < ap[c, k]:
                k -= 1
            lo[c] = k
            ap[c, hi:] = ap[c, hi]
            ap[c, :k] = ap[c, k]
        self._tab_s, self._tab_ap, self._tab_lo = s, ap, lo
        #: (C, 2) m: the object widths each type can pre-shape to (aperture minus clearance).
        self.type_width_range = np.stack(
            [ap[np.arange(C), lo] - self.clearance, ap.max(1) - self.clearance], 1
        ).astype(np.float32)
        self._build_clearance()

    def _closing_frame(self, T: np.ndarray, c: np.ndarray):
        """Contact midpoint (K, 3), closing axis y (K, 3) and the reference approach x0 (K, 3):
        the wrist +z projected normal to y (the roll origin), all in the wrist frame."""
        pt, pf = self._contacts_axis(T, c)
        y = (pf - pt) / np.linalg.norm(pf - pt, axis=1, keepdims=True)
        mid = 0.5 * (pt + pf) + 0.5 * (self._t_pad[c] - self._f_pad[c])[:, None] * y
        x0 = np.array([0.0, 0.0, 1.0]) - y[:, 2:3] * y
        n = np.linalg.norm(x0, axis=1, keepdims=True)
        alt = np.array([1.0, 0.0, 0.0]) - y[:, 0:1] * y  # y along the wrist z: use +x instead
        x0 = np.where(
            n > 1e-6, x0 / np.maximum(n, 1e-12), alt / np.linalg.norm(alt, axis=1)[:, None]
        )
        return mid, y, x0

    def _samples(self, links: set[int], dense: bool):
        """Ball samples (link (N,), centre in the link frame (N, 3), radius (N,)) of the links'
        primitives. Dense: along capsule axes and across box mid-planes every ``_SAMPLE`` m (the
        union of the balls is the primitive, boxes with rounded rims); otherwise only the
        extreme points (capsule ends, mid-plane corners), enough for a linear maximum."""
        lk, pts, rad = [], [], []
        for k in range(len(self._cap_link)):
            if self._cap_link[k] not in links:
                continue
            a, b = self._cap_a[k], self._cap_b[k]
            n = max(1, math.ceil(float(np.linalg.norm(b - a)) / _SAMPLE)) if dense else 1
            t = np.linspace(0.0, 1.0, n + 1)[:, None]
            pts.append(a + t * (b - a))
            lk += [self._cap_link[k]] * (n + 1)
            rad += [self._cap_r[k]] * (n + 1)
        for k in range(len(self._box_link)):
            if self._box_link[k] not in links:
                continue
            half = self._box_h[k]
            thin = int(np.argmin(half))
            axes = [i for i in range(3) if i != thin]
            grids = [
                np.linspace(-half[i], half[i], max(1, math.ceil(2 * half[i] / _SAMPLE)) + 1)
                if dense
                else np.array([-half[i], half[i]])
                for i in axes
            ]
            gu, gv = np.meshgrid(*grids, indexing="ij")
            loc = np.zeros((gu.size, 3))
            loc[:, axes[0]], loc[:, axes[1]] = gu.ravel(), gv.ravel()
            pts.append(self._box_c[k] + loc @ self._box_R[k].T)
            lk += [self._box_link[k]] * gu.size
            rad += [half[thin]] * gu.size
        if not pts:
            return np.zeros(0, int), np.zeros((0, 3)), np.zeros(0)
        return np.array(lk, int), np.concatenate(pts), np.array(rad)

    def _build_clearance(self) -> None:
        """Per type and table entry: the roll about the closing line, the tuck of the unused
        fingers, and the deepest feasible contact depth on a flat-topped object.

        Rolling the hand about the closing line (grasp y through the contacts) is the one rigid
        freedom that keeps both contacts where the grasp needs them. It leaves every point's y
        unchanged and trades its x against z, so it decides whether the knuckles and phalanges
        that the pre-shape puts over the object's footprint (|y| < width/2) lie above its top
        surface. For a depth d the object of a top-down grasp occupies (at least) the slab
        |y| <= w/2, -TOP_GAP <= x <= d; the palm and the wrist must stay at x <= -TOP_GAP
        everywhere, and so must the fingers outside the type's set (tucked behind the palm
        face). With x' = x - d measured from the contact level, a ball (centre (x', y), radius
        r) of the type's own fingers clears the slab for every depth d <= -x' - rx - TOP_GAP,
        rx = sqrt(r² - (|y| - w/2)²) (balls below the contact level or wholly beside the
        footprint are unconstrained); a ball of the palm-like parts for d <= -x' - r - TOP_GAP.
        The minimum over the hand is the deepest feasible depth D(roll) of the entry; the table
        keeps, per entry, the roll of the largest min(D, _DEPTH_CAP), ties broken toward the
        type's declared ``approach_angle`` tilt, and the tuck that keeps the unused fingers
        furthest back (fully curled unless another posture is >= 2 mm better).

        Rolling alone cannot fix every pre-shape: a point's y is roll-invariant, so a phalanx
        over the footprint stays there. The table therefore also picks the posture, per type
        and object width (1 mm steps), each candidate allowed to open up to ``_MAX_EXTRA``
        wider than width + clearance (symmetrically: the contacts stay centred on the grasp
        point). Stage 1, a grid of postures of the type at its declared thumb rotation: thumb
        and opposing fingers opened independently (``_N_SPLIT``²), and a coarser grid with
        the opposing fingers fanned (each finger has its own actuator; see
        ``_stage1_params``), each evaluated at ``_N_EXTRA`` widths; the type's one-parameter
        line. Stage 2, per entry short of the depth cap: a compass search from the entry's
        best grid candidate over the thumb opening, each finger's opening and (for objects
        from ``_YAW_MIN_WIDTH`` on) the thumb rotation, evaluated at exactly the entry's width
        (``_REFINE_STEPS``). Entry k serves every width in (w_{k-1}, w_k] with the candidate
        of the best capped depth there (evaluated at >= w_k, so it is conservative for
        narrower objects), a wider opening costing 0.05 m per m and a turned thumb
        ``_YAW_COST`` m per rad. The table takes ~17 s to build and ships in ``CACHE_DIR``
        (``python -m multigrasp.hands.build``); ``Hand`` loads it when the profile's key
        matches.
        """
        if self._load_table():
            return
        ch = self.chain
        C, J = len(self.grasp_types), len(self.joint_names)
        lo_w, hi_w = self.type_width_range[:, 0].astype(float), self.type_width_range[:, 1]
        w0 = np.maximum(lo_w, 0.0)
        nW = int(np.ceil((hi_w - w0).max() / _WIDTH_STEP)) + 1
        q_tab = np.zeros((C, nW, J))
        mid_tab = np.zeros((C, nW, 3))
        R_tab = np.tile(np.eye(3), (C, nW, 1, 1))
        ap_tab = np.zeros((C, nW))
        depth = np.full((C, nW), -np.inf)
        roll = np.zeros((C, nW))
        tuck = np.ones((C, nW))
        for c in range(C):
            wk = w0[c] + np.arange(nW) * _WIDTH_STEP
            # the line's pre-shapes at exactly each table width (no extra opening)
            sl = self._opening_for(np.full(nW, c), wk + self.clearance)
            q_line = self._posture(np.full(nW, c), sl)
            # stage 1: a grid over (thumb opening, finger opening, fan), the declared rotation
            X = self._stage1_params(c)
            ev = self._evaluate(c, self._split_posture(c, X), hi_w[c])
            evl = self._evaluate(c, q_line, hi_w[c])
            src = np.r_[ev["src"], -1 - evl["src"]]  # >= 0: row of X; < 0: the line
            ev = {k: np.concatenate([ev[k], evl[k]]) for k in ev}
            best, has = self._select(ev, wk, hi_w[c])
            # stage 2: a pattern search per entry around its best grid candidate (the thumb
            # rotation turned too), evaluated at exactly the entry's width, where the depth
            # falls short of the cap
            P = np.where((src >= 0)[:, None], X[np.maximum(src, 0)], np.nan)  # params per row
            for step in _REFINE_STEPS:
                need = has & (ev["d"][best] < _DEPTH_CAP) & np.isfinite(P[best, 0])
                if not need.any():
                    break
                for turn in (False, True):  # the thumb rotation turns for wide objects only
                    ks = np.flatnonzero(need & ((wk >= _YAW_MIN_WIDTH) == turn))
                    if not len(ks):
                        continue
                    X2 = self._neighbours(c, P[best[ks]], step, turn)  # (len(ks), m, 2 + F)
                    m, n_x = X2.shape[1], X2.shape[2]
                    X2 = X2.reshape(-1, n_x)
                    q2 = self._split_posture(c, X2)
                    ev2 = self._evaluate(c, q2, hi_w[c], np.repeat(wk[ks], m))
                    ev = {k: np.concatenate([ev[k], ev2[k]]) for k in ev}
                    P = np.concatenate([P, X2[ev2["src"]]])
                best, has = self._select(ev, wk, hi_w[c])
            # fallback (no candidate): the one-parameter line at that width, flagged infeasible
            qk = np.where(has[:, None], ev["q"][best], q_line)
            rk = np.where(has, ev["r"][best], 0.0)
            tk = np.where(has, ev["t"][best], 1.0)
            q_tab[c] = self._tucked(qk, np.full(nW, c), tk)
            T = kin.forward_kinematics(ch, q_tab[c])
            mid, y, x0 = self._closing_frame(T, np.full(nW, c))
            z0 = np.cross(x0, y)
            x = np.cos(rk)[:, None] * x0 + np.sin(rk)[:, None] * z0
            R_tab[c] = np.stack([x, y, np.cross(x, y)], axis=2)
            mid_tab[c] = mid
            ap_tab[c] = self._aperture(q_tab[c], np.full(nW, c))
            depth[c] = np.where(has, ev["d"][best], -np.inf)
            roll[c], tuck[c] = rk, tk
        self._tab_w0, self._tab_q, self._tab_mid, self._tab_R = w0, q_tab, mid_tab, R_tab
        self._tab_apk = ap_tab
        self._tab_roll, self._tab_depth, self._tab_tuck = roll, depth, tuck

    def table_key(self) -> str:
        """Hash of the profile's content and the table search's version and settings: the
        pre-shape table cached on disk (``table_cache_path``) is valid for this key only."""
        settings = (
            _TABLE_VERSION, _TABLE_SIZE, TOP_GAP, _N_ROLL, _DEPTH_CAP, _N_TUCK, _WIDTH_STEP,
            _N_SPLIT, _N_SPLIT_FAN, _FANS, _REFINE_STEPS, _YAW_COST, _YAW_MIN_WIDTH,
            _MAX_EXTRA, _N_EXTRA, _SAMPLE, COVER_TOLERANCE,
        )  # fmt: skip
        text = self.profile.model_dump_json() + repr(settings)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def table_cache_path(self) -> Path:
        """Where the shipped pre-shape table of this profile lives: hands/cache/<name>-<key>.npz
        (written by ``python -m multigrasp.hands.build``)."""
        return CACHE_DIR / f"{self.name}-{self.table_key()}.npz"

    def save_table(self, path: Path | None = None) -> Path:
        """Write the built pre-shape table (see ``_build_clearance``) to ``path`` (default:
        ``table_cache_path``)."""
        path = Path(path) if path is not None else self.table_cache_path()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, **{k: getattr(self, f"_tab_{k}") for k in _TABLE_FIELDS})
        tmp.replace(path)
        return path

    def _load_table(self) -> bool:
        """Load the cached pre-shape table when one matches the profile's key (else False: the
        caller builds it). Nothing is fetched or written at run time."""
        path = self.table_cache_path()
        if not self._use_cache or not path.is_file():
            return False
        try:
            with np.load(path) as z:
                tab = {k: np.array(z[k], np.float64) for k in _TABLE_FIELDS}
        except (OSError, KeyError, ValueError):
            return False
        C = len(self.grasp_types)
        if tab["w0"].shape != (C,) or tab["q"].shape[::2] != (C, len(self.joint_names)):
            return False
        for k, v in tab.items():
            setattr(self, f"_tab_{k}", v)
        return True

    # Pre-shape parameters X (n, 2 + F): the thumb-rotation offset from the declared value
    # (rad), the thumb's opening and each opposing finger's opening (in the type's order, index
    # first), openings in [0, 1] (1 = the type's open end). One actuator per finger, so every
    # such pre-shape is a posture the real hand can take.
    def _split_masks(self, c: int):
        """Joint masks of type c: thumb (J,), each opposing finger (F, J), the rotation joint."""
        p, J = self.profile, len(self.joint_names)
        ji = {n: i for i, n in enumerate(self.joint_names)}
        link_joint = {j.child: ji[j.name] for j in p.joints}
        fingers = {f.name: f for f in p.fingers}
        g = self.grasp_types[c]

        def mask(name):
            m = np.zeros(J, bool)
            for ln in fingers[name].links:
                if ln in link_joint:
                    m[link_joint[ln]] = True
            return m

        rot = ji.get(p.thumb_rotation_joint) if p.thumb_rotation_joint else None
        return mask(g.thumb), np.array([mask(f) for f in g.opposing]), rot

    def _split_posture(self, c: int, X: np.ndarray) -> np.ndarray:
        """Pre-shape parameters X (n, 2 + F) of type c -> (n, J) coupled postures."""
        ch = self.chain
        thumb, opp, rot = self._split_masks(c)
        q = np.tile(self._base[c], (len(X), 1))
        d = self._delta[c]
        q += np.where(thumb, d, 0.0)[None] * X[:, 1:2]
        for i in range(len(opp)):
            q += np.where(opp[i] & ~thumb, d, 0.0)[None] * np.clip(X[:, 2 + i : 3 + i], 0, 1)
        if rot is not None:
            q[:, rot] = np.clip(self._base[c, rot] + X[:, 0], ch.lower[rot], ch.upper[rot])
        return kin.apply_couplings(ch, q)

    def _stage1_params(self, c: int) -> np.ndarray:
        """The grid: thumb opening x finger opening, all fingers alike (``_N_SPLIT``²), and a
        coarser grid fanned by ``_FANS`` (finger i of F opens to the finger opening minus
        fan * i / (F - 1): the fingers farther from the index curled more, or less)."""
        n_f = len(self.grasp_types[c].opposing)
        g1 = np.linspace(0.0, 1.0, _N_SPLIT)
        st, sf = (x.ravel() for x in np.meshgrid(g1, g1, indexing="ij"))
        X = [np.c_[0 * st, st, np.repeat(sf[:, None], n_f, 1)]]
        if n_f > 1:
            g2 = np.linspace(0.0, 1.0, _N_SPLIT_FAN)
            a, b, f = (x.ravel() for x in np.meshgrid(g2, g2, _FANS, indexing="ij"))
            fi = np.clip(b[:, None] - f[:, None] * (np.arange(n_f) / (n_f - 1))[None], 0, 1)
            X.append(np.c_[0 * a, a, fi])
        return np.concatenate(X)

    def _neighbours(self, c: int, X: np.ndarray, step: tuple[float, float], turn: bool):
        """The compass pattern around each parameter row X (n, 2 + F): one coordinate moved by
        -/+ its step (thumb rotation rad, openings) at a time, the thumb rotation only where
        ``turn``; (n, m, 2 + F)."""
        _, _, rot = self._split_masks(c)
        k = X.shape[1]
        D = np.zeros((2 * k, k))
        for i in range(k):
            D[2 * i, i], D[2 * i + 1, i] = -step[i > 0], step[i > 0]
        if rot is None or not turn:
            D = D[2:]
        Y = X[:, None] + D[None]
        Y[..., 1:] = np.clip(Y[..., 1:], 0.0, 1.0)
        return Y

    def _evaluate(
        self, c: int, q: np.ndarray, hi: float, width: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Each candidate posture q (n, J) of type c at ``_N_EXTRA`` object widths from its
        aperture - clearance down to ``_MAX_EXTRA`` narrower (the depth only grows as the
        object narrows), or at the given widths (n,) where it opens to them: rows q, width w,
        aperture ap, roll r, depth d, tuck t, source row src, thumb-rotation offset dyaw."""
        ap = self._aperture(q, np.full(len(q), c))
        if width is None:
            wv = ap[:, None] - self.clearance - np.linspace(0.0, _MAX_EXTRA, _N_EXTRA)[None]
            ww = wv.ravel()
            src = np.repeat(np.arange(len(q)), _N_EXTRA)
        else:
            extra = ap - self.clearance - width
            src = np.flatnonzero((extra >= -1e-9) & (extra <= _MAX_EXTRA))
            ww = width[src]
        w_lo = max(float(self.type_width_range[c, 0]), 0.0)
        ok = np.isfinite(ww) & (ww > w_lo - _WIDTH_STEP - _MAX_EXTRA)
        ok &= ww < hi + _WIDTH_STEP + 1e-9
        src, ww = src[ok], ww[ok]
        qq = q[src]
        r_, d_, t_ = self._best_roll(c, qq, np.maximum(ww, 0.0) / 2)
        _, _, rot = self._split_masks(c)
        dyaw = np.zeros(len(qq)) if rot is None else qq[:, rot] - self._base[c, rot]
        return {"q": qq, "w": ww, "ap": ap[src], "r": r_, "d": d_, "t": t_, "src": src,
                "dyaw": dyaw}  # fmt: skip

    def _select(self, ev: dict[str, np.ndarray], wk: np.ndarray, hi: float):
        """Per table width wk (objects in (w_{k-1}, w_k]): the evaluated row at a width >= w_k
        with the best capped depth, a wider opening costing 0.05 m per m and a turned thumb
        ``_YAW_COST`` m per rad (allowed from ``_YAW_MIN_WIDTH`` on). Returns (row (nW,),
        whether there is one (nW,))."""
        extra = ev["ap"][None] - self.clearance - wk[:, None]
        valid = (ev["w"][None] >= wk[:, None] - 1e-9) & (extra >= -1e-9) & (extra <= _MAX_EXTRA)
        valid &= (np.abs(ev["dyaw"]) < 1e-9)[None] | (wk >= _YAW_MIN_WIDTH)[:, None]
        gain = np.minimum(ev["d"], _DEPTH_CAP) - _YAW_COST * np.abs(ev["dyaw"])
        score = np.where(valid, gain[None] - 0.05 * extra, -np.inf)
        best = np.argmax(score, 1)
        has = valid[np.arange(len(wk)), best] & (wk <= hi + _WIDTH_STEP)
        return best, has

    def _best_roll(self, c: int, q: np.ndarray, half: np.ndarray):
        """For postures q (n, J) of type c and object half-widths ``half`` (n,): the best roll
        (n,) rad, its deepest feasible depth (n,) m and the unused fingers' tuck (n,)."""
        D, tk = self._roll_depths(c, q, half)
        a = self._approach[c]
        T = kin.forward_kinematics(self.chain, q)
        _, y, x0 = self._closing_frame(T, np.full(len(q), c))
        z0 = np.cross(x0, y)
        pref = np.arctan2(z0 @ a, x0 @ a)  # the declared tilt as a roll angle
        phi = np.arange(_N_ROLL) * _ROLL_STEP - math.pi  # includes 0
        off = np.abs(np.angle(np.exp(1j * (phi[None] - pref[:, None]))))
        j = np.argmax(np.minimum(D, _DEPTH_CAP) - 2e-4 * off, 1)
        r = np.arange(len(q))
        return phi[j], D[r, j], tk[r, j]

    def _roll_depths(self, c: int, q: np.ndarray, half: np.ndarray):
        """Deepest feasible depth (n, R) m of postures q (n, J) of type c over the roll grid, and
        the unused fingers' best tuck (n, R); see ``_build_clearance``."""
        ch, p = self.chain, self.profile
        g = self.grasp_types[c]
        li = {n: i for i, n in enumerate(self.link_names)}
        finger_links = {f.name: {li[n] for n in f.links} for f in p.fingers}
        all_fingers = set().union(*finger_links.values())
        body = self._samples(set(range(len(self.link_names))) - all_fingers, dense=False)
        phi = np.arange(_N_ROLL) * _ROLL_STEP - math.pi
        cphi, sphi = np.cos(phi), np.sin(phi)
        tucks = np.linspace(0.0, 1.0, _N_TUCK)  # 0 = open, 1 = fully curled (closed limit)

        def xmax(P, r, mid, x0, z0):
            """max over samples of x' + r per entry and roll: P (n, B, 3) -> (n, R)."""
            if P.shape[1] == 0:
                return np.full((len(mid), _N_ROLL), -np.inf)
            d = P - mid[:, None]
            px, pz = np.einsum("nbi,ni->nb", d, x0), np.einsum("nbi,ni->nb", d, z0)
            return (px[..., None] * cphi + pz[..., None] * sphi + r[None, :, None]).max(1)

        n = len(q)
        T = kin.forward_kinematics(ch, q)
        mid, y, x0 = self._closing_frame(T, np.full(n, c))
        z0 = np.cross(x0, y)
        own = set().union(*(finger_links[f] for f in g.fingers))
        sl, sp, sr = self._samples(own, dense=True)
        P = self._points(T, sl, sp) - mid[:, None]
        px, py = np.einsum("nbi,ni->nb", P, x0), np.einsum("nbi,ni->nb", P, y)
        pz = np.einsum("nbi,ni->nb", P, z0)
        ey = np.maximum(np.abs(py) - half[:, None], 0.0)
        rx2 = sr[None] ** 2 - ey**2
        keep = rx2 > 0
        rx = np.sqrt(np.maximum(rx2, 0.0))
        d_slab = np.full((n, _N_ROLL), np.inf)
        for k in range(0, n, 64):  # chunks bound the (n, B, R) temporaries
            sl_ = slice(k, k + 64)
            xr = px[sl_, :, None] * cphi + pz[sl_, :, None] * sphi
            hit = keep[sl_, :, None] & (xr < rx[sl_, :, None])
            d_slab[sl_] = np.where(hit, -xr - rx[sl_, :, None], np.inf).min(1)
        d_body = -xmax(self._points(T, *body[:2]), body[2], mid, x0, z0)
        # The unused fingers: each tuck posture once (their chains hang off the palm).
        spare = {k for f in p.fingers if f.name not in g.fingers for k in finger_links[f.name]}
        d_tuck = np.full((n, _N_ROLL), np.inf)
        best_t = np.ones((n, _N_ROLL))
        if spare:
            ul, up, ur = self._samples(spare, dense=False)
            qu = np.tile(self._base[c], (_N_TUCK, 1))
            m = self._unused[c]
            qu[:, m] = ch.open[m] + tucks[:, None] * (ch.closed[m] - ch.open[m])
            Pu = self._points(kin.forward_kinematics(ch, qu), ul, up)  # (U, Bu, 3) wrist frame
            xs = np.stack(
                [xmax(np.broadcast_to(Pu[u], (n, *Pu[u].shape)), ur, mid, x0, z0)
                 for u in range(_N_TUCK)]
            )  # fmt: skip
            ub = np.argmin(xs - 0.002 * (tucks == 1.0)[:, None, None], 0)
            d_tuck = -np.take_along_axis(xs, ub[None], 0)[0]
            best_t = tucks[ub]
        return np.minimum(np.minimum(d_slab, d_body), d_tuck) - TOP_GAP, best_t

    def _posture(self, c: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Types (K,) and opening parameters s (K,) in [0, 1] -> (K, J) postures, coupled."""
        q = self._base[c] + s[:, None] * self._delta[c]
        return kin.apply_couplings(self.chain, q)

    def _contacts_axis(self, T: np.ndarray, c: np.ndarray):
        """Contact centres inside the thumb and (mean of) opposing fingers, (K, 3) each."""
        k = np.arange(len(c))
        Tt = T[k, self._t_link[c]]
        pt = np.einsum("kij,kj->ki", Tt[:, :3, :3], self._t_pt[c]) + Tt[:, :3, 3]
        Tf = T[k[:, None], self._f_link[c]]  # (K, F, 4, 4)
        pf = np.einsum("kfij,kfj->kfi", Tf[..., :3, :3], self._f_pt[c]) + Tf[..., :3, 3]
        pf = np.einsum("kf,kfi->ki", self._f_w[c], pf)
        return pt, pf

    def _aperture(self, q: np.ndarray, c: np.ndarray) -> np.ndarray:
        T = kin.forward_kinematics(self.chain, q)
        pt, pf = self._contacts_axis(T, c)
        return np.linalg.norm(pf - pt, axis=1) - self._t_pad[c] - self._f_pad[c]

    def contact_points(self, q: np.ndarray, type_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Surface contact points of K postures of the given types, wrist frame (m).

        Returns (thumb (K, 3), fingers (K, 3)): the thumb's contact and the mean of the opposing
        fingers' contacts at the type's wrap level, each moved by its pad thickness onto the
        surface facing the other; their distance is the posture's aperture.
        """
        T = kin.forward_kinematics(self.chain, q)
        c = np.broadcast_to(np.asarray(type_idx, int), T.shape[:1])
        pt, pf = self._contacts_axis(T, c)
        u = (pf - pt) / np.linalg.norm(pf - pt, axis=1, keepdims=True)
        return (
            (pt + self._t_pad[c, None] * u).astype(np.float32),
            (pf - self._f_pad[c, None] * u).astype(np.float32),
        )

    def _opening_for(self, c: np.ndarray, aperture: np.ndarray) -> np.ndarray:
        """Opening parameter s (K,) reaching ``aperture`` (K,) m, clipped to the type's range."""
        s = np.empty(len(c))
        for t in np.unique(c):  # one vectorised interpolation per type present (<= C)
            m = c == t
            lo = self._tab_lo[t]
            s[m] = np.interp(aperture[m], self._tab_ap[t, lo:], self._tab_s[lo:])
        return s

    def preshapes(self) -> np.ndarray:
        """(P, J) float32: every pre-shape ``grasp_configuration`` can return (the rows of the
        per-type width table, each once), the postures a plan's hands are posed at."""
        q = self._tab_q.reshape(-1, self._tab_q.shape[-1]).astype(np.float32)
        return np.unique(q[np.isfinite(q).all(axis=1)], axis=0)

    def grasp_configuration(
        self, type_idx: np.ndarray, width: np.ndarray, depth: np.ndarray
    ) -> GraspConfiguration:
        """Postures and wrist placement for K grasps sharing R, t, w with a parallel grasp.

        Args:
            type_idx: (K,) int grasp-type indices (or a scalar for all).
            width: (K,) m object width between the contacts.
            depth: (K,) m how far past the grasp point (along x) the contacts close.

        Returns:
            GraspConfiguration; ``wrist_in_grasp`` puts the type's contacts at x = depth,
            y = ∓a/2 (thumb at -y), z = 0 in the grasp frame, where the pre-shape's aperture a
            is width + clearance or up to 2 cm (+ one 1 mm table step) wider where that keeps
            the hand clear of a flat-topped object; the hand's roll about the closing line is
            chosen per type and width (see ``_build_clearance``). Table look-ups only: no FK.
        """
        width = np.atleast_1d(np.asarray(width, np.float64))
        depth = np.atleast_1d(np.asarray(depth, np.float64))
        c = np.atleast_1d(np.asarray(type_idx, int))
        K = max(len(width), len(depth), len(c))
        c, width, depth = (np.broadcast_to(x, (K,)) for x in (c, width, depth))
        if np.any((c < 0) | (c >= len(self.grasp_types))):
            bad = int(c[(c < 0) | (c >= len(self.grasp_types))][0])
            self.type_index(bad)  # raises UnknownGraspTypeError with the type list
        target = width + self.clearance
        lo_ap = self._tab_ap[c, self._tab_lo[c]]
        hi_ap = self._tab_ap[c, -1]
        in_range = np.isfinite(target) & (target >= lo_ap - 1e-9) & (target <= hi_ap + 1e-9)
        # the table entry of the next width up: its pre-shape holds every narrower object
        k = np.ceil((np.nan_to_num(width) - self._tab_w0[c]) / _WIDTH_STEP - 1e-6).astype(int)
        k = np.clip(k, 0, self._tab_q.shape[1] - 1)
        max_depth = np.where(in_range, self._tab_depth[c, k] - DEPTH_MARGIN, -np.inf)
        feasible = in_range & np.isfinite(depth) & (depth <= max_depth)
        roll = self._tab_roll[c, k]
        q_pre = self._tab_q[c, k]
        close_to = np.nan_to_num(width - self.profile.closing_overlap)
        q_grasp = self._tucked(
            self._posture(c, self._opening_for(c, close_to)), c, self._tab_tuck[c, k]
        )
        R = self._tab_R[c, k]  # grasp axes as columns, in the wrist frame
        origin = self._tab_mid[c, k] - np.nan_to_num(depth)[:, None] * R[:, :, 0]
        inv = np.tile(np.eye(4), (K, 1, 1))
        inv[:, :3, :3] = np.swapaxes(R, 1, 2)
        inv[:, :3, 3] = -np.einsum("kji,kj->ki", R, origin)
        return GraspConfiguration(
            q_preshape=q_pre.astype(np.float32),
            q_grasp=q_grasp.astype(np.float32),
            wrist_in_grasp=inv.astype(np.float32),
            feasible=feasible,
            max_depth=max_depth.astype(np.float32),
            roll=roll.astype(np.float32),
        )

    def _tucked(self, q: np.ndarray, c: np.ndarray, tuck: np.ndarray) -> np.ndarray:
        """Postures q (K, J) with the fingers outside each type's set at their tuck (K,)
        (0 = open, 1 = fully curled), couplings re-applied."""
        ch, m = self.chain, self._unused[c]
        if not m.any():
            return q
        t = np.where(m, ch.open + tuck[:, None] * (ch.closed - ch.open), q)
        return kin.apply_couplings(ch, t)

    def __repr__(self) -> str:
        return (
            f"Hand({self.name!r}, J={len(self.joint_names)}, C={len(self.grasp_types)}, "
            f"S={len(self._sph_r)})"
        )


_CACHE: dict[str, Hand] = {}


def get_hand(spec: str | dict[str, Any] | HandProfile) -> Hand:
    """A ``Hand`` for a shipped profile name (cached), a YAML path, an inline profile mapping,
    or a validated profile.

    Raises:
        UnknownHandError, ProfileError: see ``load_profile``.
    """
    if isinstance(spec, str) and spec in _CACHE:
        return _CACHE[spec]
    hand = Hand(load_profile(spec))
    if isinstance(spec, str) and spec in shipped_profiles():
        _CACHE[spec] = hand
    return hand
