"""Collision detection of posed hands, and their approach corridors, against the observed scene.

Two stages (docs/design.md §8):

1. **Batched sphere check** for all K candidates at once. Each posed hand is its conservative
   sphere cover (every point of the hand's capsules and boxes lies in a sphere; see
   ``Hand.sphere_cover``). The corridor from pre-grasp to grasp is the same cover translated
   back along the approach in steps, with radii grown so consecutive spheres overlap into the
   swept capsule. Spheres are tested against the support plane analytically and against the
   scene's voxel points by a compiled pass per hand (``sweep.sweeps_hit``): runs of four
   spheres are bounded, and a run looks only at the points in its bounding box (the points
   are sorted along x once per scene), stopping at the first point inside. The final pose is
   tested for all candidates; the corridor only for the survivors.
2. **Exact check** (python-fcl) for the grasps about to be returned: the hand's capsules and
   boxes, swept in steps no longer than ``EXACT_STEP``, against every *raw* observed point near
   the hand (not the voxel centroids), plus the plane analytically. A grasp that fails here is
   never reported free.

Space outside the camera's view was never observed, so neither check can clear it: in exploit
mode the planner also drops a hand whose finger reaches out of view next to an object the
image border cuts (``unseen_fingers``).

All arrays are in the cloud frame, metres.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import fcl
import numpy as np
from scipy.spatial import cKDTree

from multigrasp.planning.preprocess import SceneCloud, inside_view
from multigrasp.planning.sweep import by_x, points_in_sweep, sweeps_hit
from multigrasp.planning.threads import background

#: Exact-check sweep step (m). Between two steps a swept capsule of radius r leaves a gap of
#: r - sqrt(r^2 - (s/2)^2): 0.4 mm for the Inspire's 8 mm fingers.
EXACT_STEP = 0.005
#: Side of the triangle that stands for one observed point in the fcl scene (m).
POINT_SIZE = 2e-4
#: How far past the image border an object the border cuts may go on (m), for
#: ``unseen_fingers``: half the Inspire's 10 cm grasp width, so any object a grasp closes on.
VIEW_EDGE_REACH = 0.05
#: Observed points within this lateral distance of the view border (m) are where it cuts an
#: object: two 5 mm voxels.
VIEW_EDGE_BAND = 0.01
#: Covers from which ``covers_collide`` splits its point test over two threads.
SPLIT_COVERS = 64


@dataclass
class CollisionScene:
    """What the checks query, built once per request."""

    points: np.ndarray  # (N,3) float32 voxel points that are obstacles (support plane excluded)
    # `points` as ``sweep.by_x`` sorts them for the point tests; None: no point test
    by_x: tuple[np.ndarray, np.ndarray] | None
    plane: np.ndarray | None  # (4,) support plane, normal toward the camera
    plane_clearance: float  # the hand must stay this far above the plane (m)
    scene: SceneCloud
    view_edge: cKDTree | None = None  # over obstacle points on the view border; None: none


def build_collision_scene(scene: SceneCloud, plane_clearance: float = 0.004) -> CollisionScene:
    """Index the scene for sphere queries.

    Plane inliers are left to the analytic plane test; everything else observed is an obstacle.
    """
    pts = scene.points[~scene.on_plane] if scene.plane is not None else scene.points
    edge = None
    if scene.view is not None and len(pts):
        cut = pts[inside_view(scene.view, pts) < VIEW_EDGE_BAND]
        edge = cKDTree(cut) if len(cut) else None
    return CollisionScene(pts, by_x(pts), scene.plane, plane_clearance, scene, edge)


def unseen_fingers(
    cs: CollisionScene, centers: np.ndarray, radii: np.ndarray, fingers: np.ndarray
) -> np.ndarray:
    """(K,) bool: a hand has a finger sphere out of the camera's view within
    ``VIEW_EDGE_REACH`` of an object the view border cuts.

    centers: (K,S,3) cloud frame; radii: (S,) m; fingers: (S,) bool, the spheres to test
    (``moving_spheres``). The cut object's hidden part lies past its last observed points, where
    a finger may be inside it (the approach is then blocked); out of view far from any cut
    object, and anywhere in view, the point checks decide.
    """
    hit = np.zeros(len(centers), bool)
    if cs.view_edge is None or not fingers.any():
        return hit
    c = centers[:, fingers]
    k, s = np.nonzero(inside_view(cs.scene.view, c) < 0.0)
    if len(k):
        d, _ = cs.view_edge.query(c[k, s], k=1)
        hit[k[d < radii[fingers][s] + VIEW_EDGE_REACH]] = True
    return hit


def moving_spheres(hand) -> np.ndarray:
    """(S,) bool: the spheres of the hand's cover that move with its joints (the fingers)."""
    c_open, _ = hand.sphere_cover(hand.chain.open[None])
    c_closed, _ = hand.sphere_cover(hand.chain.closed[None])
    return np.linalg.norm(c_open[0] - c_closed[0], axis=1) > 1e-6


def covers_collide(
    cs: CollisionScene, centers: np.ndarray, radii: np.ndarray, shifts: np.ndarray | None = None
) -> np.ndarray:
    """(K,) bool for K sphere covers centers (K,S,3) with radii (S,), at every step shifts
    (K,T,3) (None: where they are): a sphere dips under the plane's keep-out height or holds
    an obstacle point (closer than its radius).

    The plane analytically for every sphere at once; the points by one compiled pass per
    cover (``sweep.sweeps_hit``) that looks, per run of four spheres, only at the points in
    the run's bounding box and stops at the first one inside.
    """
    hit = np.zeros(len(centers), bool)
    if len(centers) == 0:
        return hit
    if cs.plane is not None:
        steps = centers[:, None] if shifts is None else centers[:, None] + shifts[:, :, None]
        h = steps @ cs.plane[:3].astype(np.float32) + np.float32(cs.plane[3])  # (K,T,S)
        hit = (h < radii + cs.plane_clearance).any(axis=(1, 2))
    if cs.by_x is None or hit.all():
        return hit
    alive = np.flatnonzero(~hit)
    # every other cover on a background thread (the kernel holds no GIL): the two halves
    # have the same mix of early exits, so they finish together
    halves = [alive[::2], alive[1::2]] if len(alive) >= SPLIT_COVERS else [alive]
    pending = [
        background(sweeps_hit, cs.by_x, centers[h], radii, None if shifts is None else shifts[h])
        for h in halves[1:]
    ]
    for h, part in zip(halves, [None, *pending], strict=True):
        steps = None if shifts is None else shifts[h]
        hit[h] = sweeps_hit(cs.by_x, centers[h], radii, steps) if part is None else part.result()
    return hit


#: Posed geometry kept per hand and posing function (postures; ~2 KB each): the pre-shapes
#: come from the hand's finite width table, so plans keep asking for the same few hundred.
POSTURE_CACHE = 4096
_posed: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_posed_lock = threading.Lock()


def _per_posture(fn, q: np.ndarray, posed: tuple[int, ...]):
    """fn(q) for postures q (K,J), evaluated once per distinct posture, and across plans once
    per posture at all (``POSTURE_CACHE`` per hand).

    Pre-shapes come from the hand's 1 mm width table, so K candidates share far fewer
    postures, and forward kinematics is the costliest part of posing hands: the first use of
    a hand poses every pre-shape of its table at once (``Hand.preshapes``, one pass), so a
    plan's postures are found, not computed. ``fn`` is a bound posing method of a Hand
    (``sphere_cover``, ``primitives``); the outputs listed in `posed` have a leading K axis
    and are expanded back, the others (radii, half extents) are per-primitive constants. A
    posture's rows do not depend on the others posed with it, so cached and fresh results are
    the same numbers.
    """
    if len(q) == 0:
        return fn(q)
    uq, inverse = np.unique(q, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    with _posed_lock:
        per_hand = _posed.setdefault(fn.__self__, {})
        if fn.__name__ not in per_hand:
            table = fn.__self__.preshapes()
            per_hand[fn.__name__] = _rows_by_posture(table, fn(table), posed)
        cache = per_hand[fn.__name__]
    keys = [row.tobytes() for row in uq]
    rows = [cache.get(k) for k in keys]
    missing = [i for i, r in enumerate(rows) if r is None]
    if missing:
        fresh = _rows_by_posture(uq[missing], fn(uq[missing]), posed)
        if len(cache) + len(missing) > POSTURE_CACHE:
            cache.clear()
        cache.update(fresh)
        rows = [fresh.get(k, r) for k, r in zip(keys, rows, strict=True)]
    return tuple(
        np.stack([r[k] for r in rows])[inverse] if k in posed else rows[0][k]
        for k in range(len(rows[0]))
    )


def _rows_by_posture(q: np.ndarray, out: tuple, posed: tuple[int, ...]) -> dict:
    """{posture bytes: its outputs}: row n of each output listed in `posed` (copied, so a
    row keeps no batch alive), the others as they are."""
    return {
        row.tobytes(): tuple(o[n].copy() if k in posed else o for k, o in enumerate(out))
        for n, row in enumerate(q)
    }


def posed_spheres(hand, q: np.ndarray, wrist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The hand's sphere cover at postures q (K,J) and wrist poses (K,4,4): centres (K,S,3),
    radii (S,), cloud frame."""
    c, r = _per_posture(hand.sphere_cover, q, posed=(0,))
    # a stacked matmul is ~4x faster than the equivalent einsum (same products, float64)
    centers = c @ wrist[:, :3, :3].transpose(0, 2, 1) + wrist[:, None, :3, 3]
    return centers.astype(np.float32), np.asarray(r, np.float32)


def hands_collide(
    cs: CollisionScene,
    hand,
    q: np.ndarray,
    wrist: np.ndarray,
    approach: np.ndarray,
    approach_distance: float,
    step: float = 0.01,
) -> np.ndarray:
    """(K,) bool: the posed hand or its straight approach corridor collides.

    q: (K,J) pre-shape postures (rad); wrist: (K,4,4) wrist poses at the grasp; approach: (K,3)
    unit approach directions; the hand travels from wrist − approach_distance·approach to the
    grasp. step: corridor sampling (m); radii grow to sqrt(r² + (step/2)²) so the sampled
    spheres cover the swept volume. The final pose is tested first and the corridor only for
    the hands that survive it: most candidates that collide do so at the grasp.
    """
    K = len(q)
    if K == 0:
        return np.zeros(0, bool)
    centers, radii = posed_spheres(hand, q, wrist)
    hit = covers_collide(cs, centers, radii)
    alive = np.flatnonzero(~hit)
    if approach_distance > 0 and len(alive):
        hit[alive] = _corridor(cs, centers[alive], radii, approach[alive], approach_distance, step)
    return hit


def corridor_hits(
    cs: CollisionScene,
    centers: np.ndarray,
    radii: np.ndarray,
    approach: np.ndarray,
    approach_distance: float,
    step: float = 0.01,
) -> np.ndarray:
    """(K,) bool: the approach corridor alone (every step back along the approach except the
    final pose) of hands already posed as sphere covers, centers (K,S,3) and radii (S,),
    collides; the other arguments as hands_collide."""
    if len(approach) == 0 or approach_distance <= 0:
        return np.zeros(len(approach), bool)
    return _corridor(cs, centers, radii, approach, approach_distance, step)


def _corridor(cs, centers, radii, approach, approach_distance: float, step: float) -> np.ndarray:
    """(K,) bool for posed covers centers (K,S,3) swept back along approach (K,3)."""
    n_steps = int(np.ceil(approach_distance / step))
    offsets = np.arange(1, n_steps + 1, dtype=np.float32) * np.float32(approach_distance / n_steps)
    shifts = -offsets[None, :, None] * approach[:, None, :]  # (K,T,3)
    swept_r = np.sqrt(radii**2 + (step / 2) ** 2).astype(np.float32)
    return covers_collide(cs, centers, swept_r, shifts)


# ---------------------------------------------------------------------------------------------
# Exact check


def _capsule_objects(a: np.ndarray, b: np.ndarray, r: np.ndarray) -> list[fcl.CollisionObject]:
    """fcl capsules (local z axis, centred) for segments a→b (Nc,3) of radii r (Nc,)."""
    axis = b - a
    length = np.linalg.norm(axis, axis=1)
    R = _rotations_z_to(axis)
    mid = (a + b) / 2
    return [
        fcl.CollisionObject(fcl.Capsule(float(ri), max(float(li), 1e-6)), fcl.Transform(Ri, mi))
        for ri, li, Ri, mi in zip(r, length, R, mid, strict=True)
    ]


def _rotations_z_to(v: np.ndarray) -> np.ndarray:
    """(N,3,3) rotations whose z column is the unit vector along v (N,3) (any roll)."""
    n = np.linalg.norm(v, axis=1, keepdims=True)
    z = np.where(n > 1e-9, v / np.maximum(n, 1e-12), [0.0, 0.0, 1.0])
    ref = np.where(np.abs(z[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    x = np.cross(ref, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return np.stack([x, np.cross(z, x), z], axis=2)


def _box_objects(center, rotation, half) -> list[fcl.CollisionObject]:
    return [
        fcl.CollisionObject(fcl.Box(*(2 * h).tolist()), fcl.Transform(R, c))
        for c, R, h in zip(center, rotation, half, strict=True)
    ]


def _points_bvh(points: np.ndarray) -> fcl.BVHModel:
    """Observed points as tiny triangles in one BVH, the form fcl intersects fastest."""
    n = len(points)
    p = points.astype(np.float64)
    verts = np.concatenate([p, p + [POINT_SIZE, 0, 0], p + [0, POINT_SIZE, 0]])
    tris = np.stack([np.arange(n), np.arange(n) + n, np.arange(n) + 2 * n], axis=1)
    m = fcl.BVHModel()
    m.beginModel(len(verts), len(tris))
    m.addSubModel(verts, tris)
    m.endModel()
    return m


def posed_primitives(hand, q: np.ndarray, wrist: np.ndarray) -> dict[str, np.ndarray]:
    """The hand's capsules and boxes at q (K,J), wrist (K,4,4), in the cloud frame.

    Returns cap_a, cap_b (K,Nc,3), cap_r (Nc,), box_c (K,Nb,3), box_R (K,Nb,3,3), box_h (Nb,3).
    """
    R, t = wrist[:, None, :3, :3], wrist[:, None, :3, 3]
    a, b, r, c, Rb, h = _per_posture(hand.primitives, q, posed=(0, 1, 3, 4))
    return {
        "cap_a": np.einsum("knij,knj->kni", np.broadcast_to(R, a.shape[:2] + (3, 3)), a) + t,
        "cap_b": np.einsum("knij,knj->kni", np.broadcast_to(R, b.shape[:2] + (3, 3)), b) + t,
        "cap_r": np.asarray(r),
        "box_c": np.einsum("knij,knj->kni", np.broadcast_to(R, c.shape[:2] + (3, 3)), c) + t,
        "box_R": np.broadcast_to(R, Rb.shape) @ Rb,
        "box_h": np.asarray(h),
    }


def _plane_clear(prim: dict[str, np.ndarray], k: int, plane, clearance: float, shifts) -> bool:
    """Exact: every capsule and box of grasp k, translated by each of `shifts` (T,3), stays
    `clearance` (m) above the plane. A translation moves every height by the same amount, so
    the lowest point of the hand and the lowest shift settle it."""
    n, d = plane[:3], plane[3]
    cap_low = np.minimum(prim["cap_a"][k] @ n, prim["cap_b"][k] @ n) - prim["cap_r"]
    # A box's lowest point lies sum_j |R_j . n| h_j below its centre.
    support = np.abs(np.einsum("nij,i->nj", prim["box_R"][k], n))
    box_low = prim["box_c"][k] @ n - np.einsum("nj,nj->n", support, prim["box_h"])
    low = min(cap_low.min(initial=np.inf), box_low.min(initial=np.inf))
    return bool(low + float(np.min(shifts @ n)) + d >= clearance)


@dataclass
class PosedHands:
    """K posed hands at once (one forward-kinematics pass): primitives and sphere covers."""

    prim: dict[str, np.ndarray]  # see posed_primitives
    centers: np.ndarray  # (K,S,3)
    radii: np.ndarray  # (S,)

    @classmethod
    def of(cls, hand, q: np.ndarray, wrist: np.ndarray) -> PosedHands:
        centers, radii = posed_spheres(hand, q, wrist)
        return cls(posed_primitives(hand, q, wrist), centers, radii)


def verify_exact(
    cs: CollisionScene,
    hand,
    q: np.ndarray,
    wrist: np.ndarray,
    approach: np.ndarray,
    approach_distance: float,
) -> np.ndarray:
    """(K,) bool: True where the grasp is collision-free by the exact check.

    The posed capsules/boxes at the grasp and at every EXACT_STEP back along the corridor are
    intersected (fcl) with every raw observed point whose voxel lies within reach of the hand.
    """
    posed = PosedHands.of(hand, q, wrist) if len(q) else None
    return np.array(
        [verify_one(cs, posed, k, approach[k], approach_distance) for k in range(len(q))], bool
    )


def verify_one(
    cs: CollisionScene, posed: PosedHands, k: int, approach: np.ndarray, approach_distance: float
) -> bool:
    """The exact check of hand k of `posed` (approach (3,)); see verify_exact."""
    prim, centers, radii = posed.prim, posed.centers, posed.radii
    n_steps = int(np.ceil(approach_distance / EXACT_STEP)) if approach_distance > 0 else 0
    offsets = np.linspace(0.0, approach_distance, n_steps + 1)
    shifts = -offsets[:, None] * approach[None]
    if cs.plane is not None and not _plane_clear(prim, k, cs.plane, cs.plane_clearance, shifts):
        return False
    # The raw points inside the cover at some step; none: none inside the hand either.
    inside = points_in_sweep(cs.scene, centers[k], radii, shifts, cs.plane, cs.plane_clearance)
    if len(inside) == 0:
        return True
    pts = cs.scene.raw_points[inside]
    # The sweep is a pure translation, so move the points instead of the hand: one BVH,
    # one fcl object per step sharing it.
    bvh = _points_bvh(pts)
    manager = fcl.DynamicAABBTreeCollisionManager()
    manager.registerObjects(
        _capsule_objects(prim["cap_a"][k], prim["cap_b"][k], prim["cap_r"])
        + _box_objects(prim["box_c"][k], prim["box_R"][k], prim["box_h"])
    )
    manager.setup()
    for s in shifts:
        data = fcl.CollisionData(request=fcl.CollisionRequest())
        manager.collide(
            fcl.CollisionObject(bvh, fcl.Transform(-s)), data, fcl.defaultCollisionCallback
        )
        if data.result.is_collision:
            return False
    return True
