"""Analytic circular antipodal representation: scores and widths from the observed geometry.

No weights, deterministic (docs/design.md §5). For each seed, each candidate approach view (the
inward normal plus ``num_views - 1`` views tilted by ``view_tilt`` around it), each in-plane angle
and each depth, the parallel closing region is the slab

    x ∈ [x_min, depth],  |z| ≤ finger_half_height          (grasp frame of that angle)

of the seed's neighbourhood. The fingers close along ±y from outside everything in the slab, so
they reach the slab's two extremes along ±y: these are the contacts, and the minimum width
centred on the grasp point is ``2·max(e+, e-) + width_margin``. Each contact needs the friction
coefficient μ = tan(angle between its outward normal and the closing line); the cell scores
``clip(1.1 - max(μ+, μ-, 0.1), 0, 1)`` (GraspNet's convention) and 0 when infeasible: wider
than ``max_width``, a side with nothing to close on (extreme closer than ``min_side`` to the
grasp point), or an extreme that reaches the edge of a truncated neighbour list (the list holds
the K nearest points; what lies past it is unknown). The inward-normal view is kept unless a
tilted view's best score beats it by more than 0.05.

Contact normal rule (partial views). An overhead camera sees mostly top faces, so at a
cross-section's extreme the observed normal often points back at the camera (a top face's edge)
although the unseen side below it is graspable. For each contact:

1. If the observed normal's component perpendicular to the seed's inward normal (the plane of
   the cross-section for the un-tilted view) is at least ``in_plane_min`` (the normal is within
   ~70° of that plane), the observed normal is trusted: μ = tan(angle(n, closing line)),
   infinite when it faces away from the closing direction. The test uses the seed's normal
   rather than the tilted view so that tilting cannot make a visible slanted face look like
   an edge-on top face. An extreme lying on the slab's top or bottom cut (within half a
   ``neighbour_voxel`` of x_min or the depth) is trusted too: the surface runs on past the cut
   (a top face seen from a tilted view), so the finger meets that face, not an edge below it.
2. Otherwise μ comes from the outward normal of the cross-section's 2D boundary: the contacts
   of the same cross-section at the two neighbouring directed angles (θ ± π/A, same depth) are
   the boundary points next to this one. Projected on the y–z plane, each segment from this
   contact to a neighbour contact (3 mm to 30 mm long) is a one-sided boundary tangent, and
   μ = |u·c| / |u·w| for tangent u, closing direction c and its in-plane normal w. The worse of
   the two sides counts, so a corner (both sides falling away) scores low while a straight edge
   across the closing line or a round silhouette scores high. With neither side usable the
   contact gets ``unknown_mu``.

Contact check (exploit mode, ``contact_friction``). Rule 2's tangents join contacts of
neighbouring angles, each picked from a coarse (``neighbour_voxel``) subsample with a ragged
silhouette, and rule 1's cut test allows half a subsample voxel: a straight face crossed
obliquely (a diagonal grasp across a box's corner) can score like a face crossed square-on,
and a tilted view's contact on a top face short of the cut like a rim. The planner therefore
re-measures the contacts of a grasp it is about to return on the raw points. Where the
observed surface leaves the slab through its cut at a contact and runs on (raw points 3–10 mm
beyond it along the closing direction, within 2.5 mm along z and 8 mm along x, outside the
slab's depth range), the contact lies on that surface and its observed normal decides, as in
rule 1. Otherwise it is a silhouette: the slab's outline (its farthest point
along the closing direction in each 2 mm band of z) within 10 mm of the contact is fitted by a
line, and μ = |dy/dz|. The grasp is dropped when the score either μ gives is below the
antipodal floor.

Implementation: one KD-tree query per call (K nearest within the slab's bounding radius on a
``neighbour_voxel`` subsample of the cloud), then, per block of seeds on a pool of worker
threads, two compiled kernels (``kernels``): the contacts of every view, angle and depth (each
neighbour assigned to its depth bucket once, then per angle one pass of integer max/min over
keys that pack the quantised closing coordinate, the depth and the neighbour), and the scores
and widths of every cell from its two contacts.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch
from scipy.spatial import cKDTree

from multigrasp.errors import InvalidCloudError
from multigrasp.models.voxels import first_per_voxel

from .base import DEPTHS, Representation, grasp_angles, view_axes
from .kernels import contact_friction_rows, contact_keys, contact_scores

_MIN_BLOCK = 32  # seeds per thread task at least: smaller tasks cost more than they share
_NORMAL_VIEW_BONUS = 0.05  # score margin a tilted view needs to replace the inward normal
_MIN_TANGENT = 0.003  # shortest / longest contact-to-contact segment taken as a boundary tangent
_MAX_TANGENT = 0.03


#: Contact check: half the outline window along z, its band width, the bands a fit needs.
OUTLINE_HALF_WINDOW = 0.010  # m, about half a finger pad
OUTLINE_BIN = 0.002  # m, the sim camera's pixel pitch at 0.6 m
OUTLINE_MIN_BINS = 4
#: Contact check: raw points this far past a contact (m, along the closing direction), within
#: the tolerances along z and x and outside the slab's depth range, show the surface leaving
#: the slab through its cut and running on; this many are needed.
RUNS_ON = (0.003, 0.010)
RUNS_ON_TOLERANCE = (0.0025, 0.008)
RUNS_ON_POINTS = 3
#: the contact check's constants, in the order ``kernels.contact_friction_rows`` reads them
_CONTACT_PARAMS = np.array(
    [*RUNS_ON, *RUNS_ON_TOLERANCE, RUNS_ON_POINTS, OUTLINE_HALF_WINDOW, OUTLINE_BIN,
     OUTLINE_MIN_BINS], np.float64,
)  # fmt: skip


def friction_score(mu: np.ndarray | float) -> np.ndarray:
    """Antipodal score of a cell whose worse contact needs friction ``mu`` (GraspNet's
    convention): ``clip(1.1 - max(mu, 0.1), 0, 1)``."""
    return np.clip(1.1 - np.maximum(mu, 0.1), 0.0, 1.0)


def contact_friction(
    points: np.ndarray,
    normals: np.ndarray,
    center: np.ndarray,
    rotation: np.ndarray,
    depth: float,
    x_min: float,
    half_height: float,
    normal_of: np.ndarray | None = None,
    rows: np.ndarray | None = None,
) -> np.ndarray:
    """Friction the two contacts of one parallel grasp need, re-measured on raw points (the
    contact check in the module docstring); one compiled pass that holds no GIL.

    Args:
        points: (P,3) observed points near the grasp (raw, not subsampled), metres.
        normals: (P,3) unit outward normals at those points (e.g. their voxel's).
        center: (3,) grasp point; rotation: (3,3) columns approach x, closing y, finger z.
        depth: how far past the grasp point the slab reaches along x, metres.
        x_min: where the slab starts along x (negative: above the grasp point), metres.
        half_height: the finger's half extent along z, metres.
        normal_of, rows: a scene's raw points without gathering them: only ``points[rows]``
            (rows (R,) int64) count, with the normals ``normals[normal_of[rows]]``
            (normal_of (P,) int64, normals (N,3): their voxels'); None: every point, its own.

    Returns:
        (2,) μ at the +y and the -y contact: tan of the angle between the observed normal and
        the closing direction where the surface runs on past the contact (1e3 when it faces
        away), else |dy/dz| of the line fitted to the slab's outline within
        ``OUTLINE_HALF_WINDOW`` of it; NaN where the outline has fewer than
        ``OUTLINE_MIN_BINS`` bands.
    """
    if rows is None:
        points = np.ascontiguousarray(points, np.float64).reshape(-1, 3)
        normals = np.ascontiguousarray(normals, np.float64).reshape(-1, 3)
        rows = normal_of = np.arange(len(points), dtype=np.int64)
    return contact_friction_rows(
        np.ascontiguousarray(points),
        np.ascontiguousarray(normals),
        np.ascontiguousarray(normal_of, np.int64),
        np.ascontiguousarray(rows, np.int64),
        np.ascontiguousarray(center, np.float64).reshape(3),
        np.ascontiguousarray(rotation, np.float64).reshape(3, 3),
        float(depth),
        float(x_min),
        float(half_height),
        _CONTACT_PARAMS,
    )


def perturbed_views(normals: np.ndarray, num_views: int, tilt: float) -> np.ndarray:
    """Candidate approach views per seed.

    Args:
        normals: (M,3) unit outward normals of the seeds.
        num_views: V ≥ 1; view 0 is the inward normal, views 1..V-1 are tilted by ``tilt``
            towards evenly spaced directions of the tangent plane.
        tilt: radians.

    Returns:
        (M,V,3) float64 unit views (into the object).
    """
    v0 = -np.asarray(normals, dtype=np.float64)
    v0 /= np.linalg.norm(v0, axis=1, keepdims=True)
    if num_views == 1:
        return v0[:, None, :]
    _, t1, t2 = view_axes(v0)
    phi = 2.0 * np.pi * np.arange(num_views - 1) / (num_views - 1)
    dirs = np.cos(phi)[None, :, None] * t1[:, None] + np.sin(phi)[None, :, None] * t2[:, None]
    tilted = np.cos(tilt) * v0[:, None, :] + np.sin(tilt) * dirs
    return np.concatenate([v0[:, None, :], tilted], axis=1)


class AnalyticRepresentation:
    """Analytic representation model (see the module docstring for the method).

    Args:
        num_angles: A, in-plane angles θ_a = a·π/A.
        depths: (D,) depths past the grasp point, metres, increasing.
        max_width: widest opening, metres; wider cells are infeasible.
        num_views: V candidate approach views per seed (inward normal + V-1 tilted).
        view_tilt: tilt of the perturbed views from the inward normal, radians.
        finger_half_height: half the finger extent along z, metres.
        x_min: where the closing region starts along the approach, metres (negative = a band
            above the grasp point, towards the camera).
        width_margin: added to the enclosing width, metres.
        min_side: a side whose extreme is closer than this to the grasp point closes on
            nothing, metres.
        in_plane_min: minimum in-plane component for an observed normal to be trusted.
        unknown_mu: friction assumed when neither normal estimate is available.
        neighbour_voxel: voxel (metres) of the subsample the neighbourhoods are drawn from;
            None uses every input point (and the caller's tree).
        max_neighbours: K neighbours per seed (the seed included), at most 1024.
        block_size: seeds per thread task, at least 1.
        num_threads: worker threads of ``represent``; None takes torch's thread count (which
            honours ``OMP_NUM_THREADS``).
    """

    name = "analytic-v1"

    def __init__(
        self,
        num_angles: int = 12,
        depths: np.ndarray = DEPTHS,
        max_width: float = 0.10,
        num_views: int = 5,
        view_tilt: float = float(np.deg2rad(25.0)),
        finger_half_height: float = 0.01,
        x_min: float = -0.01,
        width_margin: float = 0.004,
        min_side: float = 0.0025,
        in_plane_min: float = 0.35,
        unknown_mu: float = 0.5,
        neighbour_voxel: float | None = 0.008,
        max_neighbours: int = 160,
        block_size: int = 512,
        num_threads: int | None = None,
    ):
        depths = np.asarray(depths, dtype=np.float32).reshape(-1)
        if num_angles < 2 or depths.size < 1 or np.any(np.diff(depths) <= 0):
            raise ValueError("need num_angles >= 2 and strictly increasing depths")
        if not 8 <= max_neighbours <= 1024:
            raise ValueError("max_neighbours must be in [8, 1024]")
        if block_size < 1:
            raise ValueError("need block_size >= 1")
        if x_min >= depths[0]:
            raise ValueError("x_min must lie before the first depth")
        self.num_angles = int(num_angles)
        self.depths = depths
        self.max_width = float(max_width)
        self.num_views = int(num_views)
        self.view_tilt = float(view_tilt)
        self.finger_half_height = float(finger_half_height)
        self.x_min = float(x_min)
        self.width_margin = float(width_margin)
        self.min_side = float(min_side)
        self.in_plane_min = float(in_plane_min)
        self.unknown_mu = float(unknown_mu)
        self.neighbour_voxel = neighbour_voxel
        self.max_neighbours = int(max_neighbours)
        self.block_size = int(block_size)
        self.num_threads = num_threads
        self.angles = grasp_angles(self.num_angles)
        # Half-width of the slab that still fits: any point beyond it makes the cell too wide.
        half_reach = 0.5 * (self.max_width - self.width_margin)
        lead = np.maximum(abs(self.x_min), self.depths.astype(np.float64))
        # Radius a neighbourhood must cover for the slab at each depth to be known in full.
        self._needed_radius = np.sqrt(lead**2 + half_reach**2 + self.finger_half_height**2)
        self.radius = float(self._needed_radius[-1]) + 1e-3
        self._edge_slack = float(neighbour_voxel or 0.005)
        a = self.num_angles
        self._cos = np.cos(self.angles.astype(np.float64)).astype(np.float32)
        self._sin = np.sin(self.angles.astype(np.float64)).astype(np.float32)
        theta = np.arange(2 * a, dtype=np.float64) * np.pi / a
        self._dir_cos = np.cos(theta).astype(np.float32)  # directed angles, (2A,)
        self._dir_sin = np.sin(theta).astype(np.float32)
        # contact_scores' constants, each rounded to float32 once (as numpy rounds a Python
        # float meeting a float32 array)
        self._cell_params = np.array(
            [
                self.width_margin,
                self.max_width,
                self.min_side,
                self._edge_slack,
                self.in_plane_min,
                self.unknown_mu,
                self.x_min + 0.5 * self._edge_slack,
                _MIN_TANGENT,
                _MAX_TANGENT,
                0.5 * self._edge_slack,
            ],
            np.float32,
        )

    # ------------------------------------------------------------------ public API

    def represent(
        self,
        points: np.ndarray,
        normals: np.ndarray,
        seed_index: np.ndarray,
        tree: cKDTree | None = None,
        skip: np.ndarray | None = None,
        approach_ok: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    ) -> Representation:
        """Representation of the seeds of a preprocessed cloud.

        Args:
            points: (N,3) scene points, cloud frame, metres (5 mm voxel-downsampled).
            normals: (N,3) unit normals oriented towards the camera (outward).
            seed_index: (M,) int indices of the grasp points in ``points``.
            tree: optional ``cKDTree`` over ``points`` (used when ``neighbour_voxel`` is None).
            skip: optional (M,) bool, seeds the caller has already ruled out: not computed.
            approach_ok: optional test ``(seeds (M',3), views (M',3)) -> (M',) bool`` (float32
                in, cloud frame) of the approaches the caller accepts; a seed none of whose
                candidate views passes is not computed either (its best view would not pass).

        Returns:
            A :class:`Representation` with (M,A,D) scores and widths and the best view per seed.
            A seed not computed (``skip``, ``approach_ok``) scores 0 with width 0 in every
            cell (infeasible) and keeps its inward normal as its view.

        Raises:
            InvalidCloudError: malformed, empty or non-finite input, or seed indices out of range.
        """
        points, normals, seed_index = self._validate(points, normals, seed_index)
        m = seed_index.shape[0]
        if skip is not None:
            skip = np.asarray(skip, bool)
            if skip.shape != (m,):
                raise ValueError(f"skip must be ({m},) bool, got {skip.shape}")
        if m and approach_ok is not None:
            views = perturbed_views(normals[seed_index], self.num_views, self.view_tilt)
            seeds32 = points[seed_index]
            reachable = np.zeros(m, bool)
            for v in range(views.shape[1]):
                reachable |= approach_ok(seeds32, views[:, v].astype(np.float32))
            skip = ~reachable if skip is None else skip | ~reachable
        if skip is None or not skip.any():
            return self._represent(points, normals, seed_index, tree)
        # Seeds are independent: computing a subset gives the same rows.
        keep = np.flatnonzero(~skip)
        part = self._represent(points, normals, seed_index[keep], tree)
        a, d = self.num_angles, self.depths.shape[0]
        scores = np.zeros((m, a, d), np.float32)
        widths = np.zeros((m, a, d), np.float32)
        views = perturbed_views(normals[seed_index], 1, self.view_tilt)[:, 0].astype(np.float32)
        scores[keep], widths[keep], views[keep] = part.scores, part.widths, part.views
        return self._result(points[seed_index], views, scores, widths, seed_index)

    def _represent(
        self, points: np.ndarray, normals: np.ndarray, seed_index: np.ndarray, tree
    ) -> Representation:
        """:meth:`represent` of validated input, every seed computed."""
        m = seed_index.shape[0]
        a, d = self.num_angles, self.depths.shape[0]
        seeds = points[seed_index]
        if m == 0:
            return self._empty(seeds, seed_index)

        if self.neighbour_voxel:
            keep = first_per_voxel(points, float(self.neighbour_voxel))
            cloud, cloud_normals = points[keep], normals[keep]
            cloud_tree = cKDTree(cloud, balanced_tree=False)
        else:
            cloud, cloud_normals = points, normals
            cloud_tree = tree if tree is not None else cKDTree(points)

        threads = max(1, int(self.num_threads or torch.get_num_threads()))
        k = self.max_neighbours
        dist, nbr = cloud_tree.query(
            seeds, k=k - 1, distance_upper_bound=self.radius, workers=threads
        )
        # A full neighbour list may have left points out: only the K-th distance is known covered.
        covered_radius = np.where(np.isfinite(dist[:, -1]), dist[:, -1], np.inf)
        # Half-width along y up to which the slab at each depth is fully inside the covered ball.
        lead = np.maximum(abs(self.x_min), self.depths.astype(np.float64))
        safe_sq = covered_radius[:, None] ** 2 - lead[None, :] ** 2 - self.finger_half_height**2
        safe_half = np.sqrt(np.maximum(safe_sq, 0.0)).astype(np.float32)  # (M,D), inf if complete

        pad = nbr >= cloud.shape[0]
        nbr = np.where(pad, 0, nbr)
        # Neighbour 0 is the seed itself, exact position and normal.
        pad = np.concatenate([np.zeros((m, 1), bool), pad], axis=1)
        seed_normals = normals[seed_index]

        views = perturbed_views(normals[seed_index], self.num_views, self.view_tilt)  # (M,V,3)
        v = views.shape[1]
        frames = np.stack(view_axes(views.reshape(-1, 3)), axis=1).reshape(m, v, 3, 3)

        scores = np.empty((m, a, d), np.float32)
        widths = np.empty((m, a, d), np.float32)
        best_view = np.empty((m,), np.int64)
        frames32 = frames.astype(np.float32)
        kc = np.empty((m, v, 2 * a, d), np.int32)
        xs = np.empty((m, v, k), np.float32)
        ys = np.empty((m, v, k), np.float32)
        zs = np.empty((m, v, k), np.float32)

        def block(lo: int, hi: int) -> None:
            # the block's neighbours gathered here, on the worker thread
            rel = np.empty((hi - lo, k, 3), np.float32)
            rel[:, 0] = 0.0
            rel[:, 1:] = cloud[nbr[lo:hi]] - seeds[lo:hi, None, :]
            nrm = np.empty((hi - lo, k, 3), np.float32)
            nrm[:, 0] = seed_normals[lo:hi]
            nrm[:, 1:] = cloud_normals[nbr[lo:hi]]
            self._extremes(
                rel,
                pad[lo:hi],
                frames32[lo:hi],
                kc[lo:hi],
                xs[lo:hi],
                ys[lo:hi],
                zs[lo:hi],
            )
            s, w = self._cells(
                kc[lo:hi],
                xs[lo:hi],
                ys[lo:hi],
                zs[lo:hi],
                nrm,
                frames32[lo:hi],
                safe_half[lo:hi],
            )
            # Best view by best score, mean score breaking ties; the inward normal keeps the
            # seed unless a tilted view is clearly better.
            key = s.max(axis=(2, 3)) + 1e-3 * s.mean(axis=(2, 3))  # (Mc,V)
            key[:, 0] += _NORMAL_VIEW_BONUS
            best = np.argmax(key, axis=1)
            rows = np.arange(hi - lo)
            scores[lo:hi] = s[rows, best]
            widths[lo:hi] = w[rows, best]
            best_view[lo:hi] = best

        # Seeds are independent, so neither the block size nor the thread count changes a
        # result. Blocks run on a pool of worker threads (the compiled kernels hold no GIL),
        # each no larger than an even share per thread, so the threads finish together.
        workers = max(1, min(threads, -(-m // _MIN_BLOCK)))
        step = min(self.block_size, -(-m // workers))
        blocks = [(lo, min(lo + step, m)) for lo in range(0, m, step)]
        if workers > 1:
            with ThreadPoolExecutor(min(workers, len(blocks))) as pool:
                list(pool.map(lambda b: block(*b), blocks))
        else:
            for b in blocks:
                block(*b)

        views = views[np.arange(m), best_view].astype(np.float32)
        return self._result(seeds, views, scores, widths, seed_index)

    # ------------------------------------------------------------------ internals

    def _validate(
        self, points: np.ndarray, normals: np.ndarray, seed_index: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        points = np.asarray(points)
        normals = np.asarray(normals)
        if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] == 0:
            raise InvalidCloudError(f"points must be a non-empty (N,3) array, got {points.shape}")
        if normals.shape != points.shape:
            raise InvalidCloudError(
                f"normals must match points {points.shape}, got {normals.shape}"
            )
        points = points.astype(np.float32, copy=False)
        normals = normals.astype(np.float32, copy=False)
        if not (np.isfinite(points).all() and np.isfinite(normals).all()):
            raise InvalidCloudError("points and normals must be finite")
        lengths = np.linalg.norm(normals, axis=1, keepdims=True)
        if np.any(lengths < 1e-6):
            raise InvalidCloudError("normals must be non-zero")
        normals = normals / lengths
        seed_index = np.asarray(seed_index)
        if seed_index.ndim != 1 or (seed_index.size and seed_index.dtype.kind not in "iu"):
            raise InvalidCloudError("seed_index must be a 1-D integer array")
        seed_index = seed_index.astype(np.int64)
        if seed_index.size and (seed_index.min() < 0 or seed_index.max() >= points.shape[0]):
            raise InvalidCloudError("seed_index out of range of points")
        return points, normals, seed_index

    def _empty(self, seeds: np.ndarray, seed_index: np.ndarray) -> Representation:
        a, d = self.num_angles, self.depths.shape[0]
        empty = np.zeros((0, a, d), np.float32)
        return self._result(
            seeds.reshape(0, 3), np.zeros((0, 3), np.float32), empty, empty.copy(), seed_index
        )

    def _result(
        self,
        seeds: np.ndarray,
        views: np.ndarray,
        scores: np.ndarray,
        widths: np.ndarray,
        seed_index: np.ndarray,
    ) -> Representation:
        """The Representation of seeds (M,3) m with their views (M,3), scores and widths
        (M,A,D), under this model's angles, depths and width limit."""
        return Representation(
            points=seeds.astype(np.float32),
            views=views,
            scores=scores,
            widths=widths,
            angles=self.angles.copy(),
            depths=self.depths.copy(),
            seed_index=seed_index,
            max_width=self.max_width,
        )

    def _extremes(
        self,
        rel: np.ndarray,
        pad: np.ndarray,
        frames: np.ndarray,
        kc_out: np.ndarray,
        xs_out: np.ndarray,
        ys_out: np.ndarray,
        zs_out: np.ndarray,
    ) -> None:
        """Contacts of a block of seeds for every view, angle and depth (the dense stage,
        :func:`kernels.contact_keys`; the arrays as documented there)."""
        contact_keys(
            rel,
            pad,
            frames,
            self._cos,
            self._sin,
            self.depths,
            np.float32(self.x_min),
            np.float32(self.finger_half_height),
            kc_out,
            xs_out,
            ys_out,
            zs_out,
        )

    def _cells(
        self,
        kc: np.ndarray,
        xs: np.ndarray,
        ys: np.ndarray,
        zs: np.ndarray,
        nrm: np.ndarray,
        frames: np.ndarray,
        safe_half: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Scores and widths of a block of seeds for every view from its contacts
        (:func:`kernels.contact_scores`).

        Args:
            kc, xs, ys, zs: as written by :meth:`_extremes`.
            nrm: (C,K,3) float32 neighbour unit normals, cloud frame.
            frames: (C,V,3,3) float32 angle-0 view frames, rows x, y, z axes.
            safe_half: (C,D) float32 half-width (metres) up to which the neighbour list covers
                the slab at that depth; inf where the list is complete.

        Returns:
            scores (C,V,A,D) float32 and widths (C,V,A,D) float32 metres.
        """
        c, v = kc.shape[:2]
        shape = (c, v, self.num_angles, self.depths.shape[0])
        scores = np.empty(shape, np.float32)
        widths = np.empty(shape, np.float32)
        contact_scores(
            kc,
            xs,
            ys,
            zs,
            np.ascontiguousarray(nrm),
            frames,
            np.ascontiguousarray(safe_half),
            self._dir_cos,
            self._dir_sin,
            self.depths,
            self._cell_params,
            scores,
            widths,
        )
        return scores, widths
