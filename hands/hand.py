"""The runtime hand: postures per grasp type and width, posed collision geometry, actuator map.

Conventions (DESIGN §4):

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

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import kinematics as kin
from .profile import HandProfile, load_profile, shipped_profiles
from .taxonomy import GraspType, grasp_types, type_index

#: Sphere-cover tolerance: no sphere point lies farther than this outside the hand (m).
COVER_TOLERANCE = 0.0019
_TABLE_SIZE = 401  # samples of the opening parameter per type; interpolation error << 0.1 mm


@dataclass
class GraspConfiguration:
    """Postures and wrist placement of K grasps (see the module docstring for the frames).

    Attributes:
        q_preshape: (K, J) rad, the type's pre-shape opened to width + clearance.
        q_grasp: (K, J) rad, the closing posture (aimed ``closing_overlap`` below the width,
            i.e. closed past contact, for a force-limited controller or the simulator).
        wrist_in_grasp: (K, 4, 4) the wrist frame expressed in the grasp frame.
        feasible: (K,) bool, width + clearance lies within what the type can open / close to.
    """

    q_preshape: np.ndarray
    q_grasp: np.ndarray
    wrist_in_grasp: np.ndarray
    feasible: np.ndarray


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

    def __init__(self, profile: HandProfile):
        self.profile = profile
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
        T = kin.forward_kinematics(self.chain, q)
        a = self._points(T, self._cap_link, self._cap_a)
        b = self._points(T, self._cap_link, self._cap_b)
        return a.astype(np.float32), b.astype(np.float32), self._cap_r.astype(np.float32)

    def boxes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Posed boxes: centre (K, Nb, 3) m, rotation (K, Nb, 3, 3) (columns = box axes in the
        wrist frame), half extents (Nb, 3) m."""
        T = kin.forward_kinematics(self.chain, q)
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
            y = ∓(width + clearance)/2 (thumb at -y), z = 0 in the grasp frame.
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
        feasible = np.isfinite(target) & (target >= lo_ap - 1e-9) & (target <= hi_ap + 1e-9)
        q_pre = self._posture(c, self._opening_for(c, np.nan_to_num(target)))
        close_to = np.nan_to_num(width - self.profile.closing_overlap)
        q_grasp = self._posture(c, self._opening_for(c, close_to))

        T = kin.forward_kinematics(self.chain, q_pre)
        pt, pf = self._contacts_axis(T, c)
        y = (pf - pt) / np.linalg.norm(pf - pt, axis=1, keepdims=True)
        mid = 0.5 * (pt + pf) + 0.5 * (self._t_pad[c] - self._f_pad[c])[:, None] * y
        a = self._approach[c]
        x = a - np.sum(a * y, axis=1, keepdims=True) * y
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        z = np.cross(x, y)
        R = np.stack([x, y, z], axis=2)  # grasp axes as columns, in the wrist frame
        origin = mid - np.nan_to_num(depth)[:, None] * x
        inv = np.tile(np.eye(4), (K, 1, 1))
        inv[:, :3, :3] = np.swapaxes(R, 1, 2)
        inv[:, :3, 3] = -np.einsum("kji,kj->ki", R, origin)
        return GraspConfiguration(
            q_preshape=q_pre.astype(np.float32),
            q_grasp=q_grasp.astype(np.float32),
            wrist_in_grasp=inv.astype(np.float32),
            feasible=feasible,
        )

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
