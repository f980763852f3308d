"""The ranking terms of exploit mode: named scorers and checks, each with its option and an
off switch (docs/pipeline.md, "Scorers").

Explore mode uses none of them: it is the paper's data-collection policy, as the shipped
trials were taken. Each term is a small frozen class with ``name`` (what the docs and the
diagnostics call it), ``option`` (the :class:`~multigrasp.planning.options.PlanOptions` field
that sets it) and ``active(ctx)`` (False when that option switches it off). The stages call
them at one place each:

==================  ==============  ======================  ==================================
term                stage           option (off)            effect
==================  ==============  ======================  ==================================
AntipodalFloor      decision        min_antipodal (0)       cells below the floor not ranked
LeverArmWeight      ranking         centroid_scale (0)      × 1/(1+(d/scale)²), d to centroid
AntipodalWeight     ranking         antipodal_scale (0)     × min(1, s/scale), model only
ConfidenceCut       ranking         min_score (0)           cells below the cut dropped
ThumbSide           candidates      thumb_side (false)      turn so the centroid is thumb-side
UnseenSpace         collision       unseen_check (false)    fingers in unobserved space refused
ContactCheck        verification    contact_check (false)   contacts re-measured on raw points
SecondPass          second_pass     second_pass (false)     top up from the seeds' next cells
==================  ==============  ======================  ==================================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from multigrasp.models.representation.analytic import (
    OUTLINE_HALF_WINDOW,
    RUNS_ON,
    RUNS_ON_TOLERANCE,
    contact_friction,
    friction_score,
)
from multigrasp.models.representation.base import Representation
from multigrasp.planning import collision
from multigrasp.planning.grasps import GraspArray, frame_pose
from multigrasp.planning.options import MIN_SCORE
from multigrasp.planning.preprocess import SceneCloud, object_segments

if TYPE_CHECKING:
    from multigrasp.planning.context import Part, PlanContext


# ----------------------------------------------------------------------------- the terms
@dataclass(frozen=True)
class AntipodalFloor:
    """Exploit ranks only cells whose antipodal score reaches ``min_antipodal``.

    In the shipped exploration set the grasps below 0.3 succeeded 31-42 % of the time
    (>= 51 % above), and they are 7 % of its trials, too few for the decision model to rank
    them: left in, they are where it is most overconfident (docs/experiments.md)."""

    name: ClassVar[str] = "antipodal_floor"
    option: ClassVar[str] = "min_antipodal"

    def active(self, ctx: PlanContext) -> bool:
        return ctx.options.min_antipodal > 0

    def mask(self, ctx: PlanContext, rep: Representation) -> np.ndarray:
        """(M,A,D,1) bool: the cells at or above the floor."""
        return (rep.scores >= ctx.options.min_antipodal)[..., None]


@dataclass(frozen=True)
class LeverArmWeight:
    """Weighs a seed's cells by 1 / (1 + (d / centroid_scale)²), d the horizontal distance
    (m) from the grasp point to its segment's centroid: the farther off the centre, the more
    torque gravity puts on the grasp while lifting. The decision model's input is local: it
    cannot see where the object's centre is (``centroid_weight``)."""

    name: ClassVar[str] = "lever_arm_weight"
    option: ClassVar[str] = "centroid_scale"

    def active(self, ctx: PlanContext) -> bool:
        return ctx.options.centroid_scale > 0

    def seed_weight(self, ctx: PlanContext) -> np.ndarray:
        """(M,) float32 per seed (the parts share the seeds), computed once per plan."""
        return ctx.memo(
            self.name,
            lambda: centroid_weight(
                ctx.scene, ctx.seeds, ctx.options.centroid_scale, centroids=ctx.seed_centroids()
            ),
        )

    def weight(self, ctx: PlanContext, part: Part) -> np.ndarray:
        """(M,1,1,1) float32."""
        return self.seed_weight(ctx)[:, None, None, None]


@dataclass(frozen=True)
class AntipodalWeight:
    """With a decision model, weighs each cell by min(1, s / antipodal_scale), s its
    antipodal score: success climbs with s up to about 0.6 and is flat above it, and the
    raw-point model cannot read s off its input (``antipodal_weight``). The antipodal prior's
    scores already are s, so it never gets this weight."""

    name: ClassVar[str] = "antipodal_weight"
    option: ClassVar[str] = "antipodal_scale"

    def active(self, ctx: PlanContext) -> bool:
        return ctx.decision is not None and ctx.options.antipodal_scale > 0

    def weight(self, ctx: PlanContext, part: Part) -> np.ndarray:
        """(M,A,D,1) float32."""
        return antipodal_weight(part.rep.scores, ctx.options.antipodal_scale)[..., None]


@dataclass(frozen=True)
class ConfidenceCut:
    """Drops cells whose ranking score is below ``min_score`` (default ``MIN_SCORE`` with a
    decision model: below it the model predicts a failure, and trying one costs the cell more
    time than stopping or asking for help; 0 with the antipodal prior, whose scores are not
    probabilities). Zeroed cells are never candidates, in either collision pass."""

    name: ClassVar[str] = "confidence_cut"
    option: ClassVar[str] = "min_score"

    def threshold(self, ctx: PlanContext) -> float:
        if ctx.options.min_score is not None:
            return float(ctx.options.min_score)
        return MIN_SCORE if ctx.decision is not None else 0.0

    def active(self, ctx: PlanContext) -> bool:
        return self.threshold(ctx) > 0

    def apply(self, ctx: PlanContext, scores: np.ndarray) -> np.ndarray:
        tau = self.threshold(ctx)
        return np.where(scores >= tau, scores, 0.0).astype(np.float32)

    def below(self, ctx: PlanContext, scores: np.ndarray) -> np.ndarray:
        """The cells ``apply`` zeroes, with their scores (0 elsewhere)."""
        tau = self.threshold(ctx)
        return np.where(scores < tau, scores, 0.0).astype(np.float32)


@dataclass(frozen=True)
class ThumbSide:
    """Turns each candidate, where that helps, so its object's centroid lies on the thumb's
    side of the grasp plane (``thumb_side``). Scores are unchanged."""

    name: ClassVar[str] = "thumb_side"
    option: ClassVar[str] = "thumb_side"

    def active(self, ctx: PlanContext) -> bool:
        return ctx.options.thumb_side

    def apply(self, ctx: PlanContext, grasps: GraspArray) -> GraspArray:
        return thumb_side(grasps, ctx.seed_centroids())


@dataclass(frozen=True)
class UnseenSpace:
    """Refuses a posed hand whose fingers reach into space the camera never observed (behind
    an object's visible surface, past the image border): what is there is unknown, and a cut
    off object's hidden half is where such fingers land (``collision.unseen_fingers``)."""

    name: ClassVar[str] = "unseen_space"
    option: ClassVar[str] = "unseen_check"

    def active(self, ctx: PlanContext) -> bool:
        return ctx.options.unseen_check

    def hits(self, ctx: PlanContext, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """(K,) bool."""
        return collision.unseen_fingers(ctx.collision_scene, centers, radii, ctx.fingers)


@dataclass(frozen=True)
class ContactCheck:
    """The antipodal floor again, on the contacts of a grasp about to be accepted,
    re-measured on the raw points rather than the voxel cloud (``contacts_hold``)."""

    name: ClassVar[str] = "contact_check"
    option: ClassVar[str] = "contact_check"

    def active(self, ctx: PlanContext) -> bool:
        return ctx.options.contact_check and ctx.options.min_antipodal > 0

    def holds(self, ctx: PlanContext, grasps: GraspArray, j: int) -> bool:
        return contacts_hold(ctx.representation, ctx.scene, grasps, j, ctx.options.min_antipodal)


@dataclass(frozen=True)
class SecondPass:
    """When fewer than top_k grasps survive, tops them up from the seeds' next cells: each
    seed's best cell collided (a flat object on the table, a crowded corner), but its other
    angles, depths and types may not."""

    name: ClassVar[str] = "second_pass"
    option: ClassVar[str] = "second_pass"

    def active(self, ctx: PlanContext) -> bool:
        return ctx.options.second_pass


#: Every term, in pipeline order (the docs' table, the tests' off-switch checks).
TERMS = (AntipodalFloor, LeverArmWeight, AntipodalWeight, ConfidenceCut, ThumbSide,
         UnseenSpace, ContactCheck, SecondPass)  # fmt: skip


def score_bound(ctx: PlanContext) -> tuple[float, np.ndarray | None]:
    """(tau, seed weight): the confidence cut's threshold (0 when off) and the lever-arm
    weight (M,) (None when off), the bounds ``planning.pruning`` skips work by. With fallback
    grasps asked for, the cells below the cut are wanted too: tau 0, nothing is skipped."""
    cut = CONFIDENCE_CUT.active(ctx) and ctx.options.fallback == 0
    tau = CONFIDENCE_CUT.threshold(ctx) if cut else 0.0
    weight = LEVER_ARM_WEIGHT.seed_weight(ctx) if LEVER_ARM_WEIGHT.active(ctx) else None
    return tau, weight


# ----------------------------------------------------------------------------- functions
def segment_centroids(
    scene: SceneCloud, seed_index: np.ndarray, labels: np.ndarray | None = None
) -> np.ndarray:
    """(M,3) float64 centroid (m, cloud frame) of each seed's object segment
    (``preprocess.object_segments``, or its ``labels`` (N,) when already computed); NaN for a
    seed on no segment (the table, a stray)."""
    labels = object_segments(scene) if labels is None else labels
    seg = labels[seed_index]
    out = np.full((len(seed_index), 3), np.nan)
    obj = labels >= 0
    if not obj.any():
        return out
    lab, pts = labels[obj], scene.points[obj].astype(np.float64)
    centroid = np.stack([np.bincount(lab, pts[:, k]) for k in range(3)], 1)
    centroid /= np.maximum(np.bincount(lab), 1)[:, None]  # strays that joined others: empty
    out[seg >= 0] = centroid[seg[seg >= 0]]
    return out


def centroid_weight(
    scene: SceneCloud, seed_index: np.ndarray, scale: float, centroids: np.ndarray | None = None
) -> np.ndarray:
    """(M,) float32 ranking weight 1 / (1 + (d / scale)^2) of the seeds (indices into
    ``scene.points``), d (m) the distance from the seed to the centroid of its segment
    (``preprocess.object_segments``), horizontal when the up direction is known (the camera
    pose's gravity, else the support plane's normal): the lever arm gravity acts on.
    ``centroids``: the seeds' ``segment_centroids`` when already computed."""
    centroid = segment_centroids(scene, seed_index) if centroids is None else centroids
    on = np.isfinite(centroid[:, 0])
    offset = np.where(on[:, None], centroid - scene.points[seed_index], 0.0)
    up = scene.up if scene.up is not None else (None if scene.plane is None else scene.plane[:3])
    if up is not None:
        up = np.asarray(up, np.float64) / np.linalg.norm(up)
        offset -= (offset @ up)[:, None] * up
    d = np.linalg.norm(offset, axis=1)
    return (1.0 / (1.0 + (d / scale) ** 2)).astype(np.float32)


def antipodal_weight(scores: np.ndarray, scale: float) -> np.ndarray:
    """(M,A,D) float32 ranking weight min(1, s / scale) of antipodal scores s (M,A,D) in
    [0, 1]: a decision model's success probability counts in full only where the parallel
    grasp's friction and closing are sound; scale > 0."""
    return np.minimum(np.asarray(scores, np.float32) / np.float32(scale), 1.0)


#: Half a turn about the grasp's approach axis (x): the same parallel grasp, thumb side swapped.
_TWIN = np.diag([1.0, -1.0, -1.0])


def thumb_side(grasps: GraspArray, centroids: np.ndarray) -> GraspArray:
    """Each grasp, or its twin, whichever holds the object's centroid on the thumb's side of
    the grasp plane.

    A grasp turned by π about its approach axis is the same parallel grasp (contacts, closing
    line, width, depth) with the thumb on the other contact, and the hand's palm across the
    grasp plane. An asymmetric hand holds an object whose mass lies toward its thumb's base
    (into the web between thumb and fingers) and drops one whose mass hangs off the far edge
    of the palm, outside the hand (docs/experiments.md, "Thumb side"). The thumb's side is
    where the wrist frame's +y points (docs/design.md §4); the grasp plane holds the approach
    and the closing line, and the centroid's side of it is what the twin changes.

    Args:
        grasps: K candidates, cloud frame; ``seed`` indexes ``centroids``.
        centroids: (M,3) segment centroid of each seed (m), NaN where unknown (kept as is).

    Returns:
        The grasps, the flipped ones with rotation, wrist and pre-grasp turned (postures,
        scores and features unchanged: the decision model scores the parallel grasp's cell).
    """
    if len(grasps) == 0:
        return grasps
    # which side of the grasp plane (approach and closing line) holds the centroid, and which
    # the thumb's base: the twin mirrors both across the plane
    normal = grasps.rotation[:, :, 2].astype(np.float64)
    off = np.einsum("kj,kj->k", centroids[grasps.seed] - grasps.translation, normal)
    thumb = np.einsum("kj,kj->k", grasps.wrist[:, :3, 1], normal)
    flip = np.flatnonzero(np.isfinite(off) & (off * thumb < 0.0))
    if len(flip) == 0:
        return grasps
    R = grasps.rotation[flip].astype(np.float64)
    t = grasps.translation[flip].astype(np.float64)
    # the rigid motion taking the grasp frame to its twin's, applied to the hand's poses
    turn = frame_pose(R @ _TWIN, t) @ np.linalg.inv(frame_pose(R, t))
    out = grasps.take(np.arange(len(grasps)))
    out.rotation[flip] = (R @ _TWIN).astype(out.rotation.dtype)
    out.wrist[flip] = turn @ out.wrist[flip]
    out.pregrasp[flip] = turn @ out.pregrasp[flip]
    return out


def contacts_hold(rep, scene: SceneCloud, grasps: GraspArray, j: int, floor: float) -> bool:
    """Grasp j's contacts, re-measured on the raw points (``contact_friction``: the observed
    normal where the surface runs on past a contact, else the outline's slope), score at
    least ``floor``; a side too sparsely observed to fit keeps its representation score.
    ``rep``: the representation model (its finger geometry)."""
    t, R, depth = grasps.translation[j], grasps.rotation[j], float(grasps.depth[j])
    reach = np.sqrt(
        (max(abs(rep.x_min), depth) + RUNS_ON_TOLERANCE[1]) ** 2
        + (0.5 * float(grasps.width[j]) + RUNS_ON[1]) ** 2
        + (rep.finger_half_height + OUTLINE_HALF_WINDOW) ** 2
    )
    voxels = np.asarray(scene.tree.query_ball_point(t, reach + scene.voxel_size), np.int64)
    voxels = voxels[~scene.on_plane[voxels]]  # the support is not a contact
    mu = contact_friction(
        scene.raw_points,
        scene.normals,
        t,
        R,
        depth,
        rep.x_min,
        rep.finger_half_height,
        normal_of=scene.raw_voxel,
        rows=scene.raw_indices_in_voxels(voxels),
    )
    return not bool(np.any(friction_score(mu[np.isfinite(mu)]) < floor))


#: The terms' default instances (the stages' defaults).
ANTIPODAL_FLOOR = AntipodalFloor()
LEVER_ARM_WEIGHT = LeverArmWeight()
ANTIPODAL_WEIGHT = AntipodalWeight()
CONFIDENCE_CUT = ConfidenceCut()
THUMB_SIDE = ThumbSide()
UNSEEN_SPACE = UnseenSpace()
CONTACT_CHECK = ContactCheck()
SECOND_PASS = SecondPass()
