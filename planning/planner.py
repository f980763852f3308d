"""The planner pipeline of DESIGN §3: one cloud in, ranked collision-free hand grasps out.

preprocess → seeds → representation → decision (or the antipodal prior) → top-K candidates →
multi-finger pose per grasp type → collision (posed hand + approach corridor) → NMS → exact
verification of what is returned. Each stage is a function over arrays; `Planner` only holds
what loads once (representation model, decision checkpoints, hands).
"""

from __future__ import annotations

import functools
import json
import time
import uuid
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from multigrasp.errors import InvalidParameterError
from multigrasp.hands.hand import Hand, get_hand
from multigrasp.hands.profile import shipped_profiles
from multigrasp.models.decision import WEIGHTS_DIR, DecisionPolicy, load_checkpoint
from multigrasp.models.features import model_inputs, needs_points, seed_neighbourhoods
from multigrasp.models.representation.analytic import (
    OUTLINE_HALF_WINDOW,
    RUNS_ON,
    RUNS_ON_TOLERANCE,
    AnalyticRepresentation,
    contact_friction,
    friction_score,
)
from multigrasp.models.representation.base import Representation, grasp_rotation
from multigrasp.planning import collision
from multigrasp.planning.grasps import GraspArray, frame_pose
from multigrasp.planning.preprocess import (
    SceneCloud,
    Workspace,
    object_segments,
    preprocess,
    select_seeds,
)
from multigrasp.planning.pruning import (
    approach_test,
    hopeless_seeds,
    model_rows,
    score_ceiling,
)
from multigrasp.planning.threads import single_threaded_blas

Mode = Literal["exploit", "explore"]
#: Relative score given up per depth index short of the deepest under the antipodal prior:
#: a tie-break, far below any real score step, that keeps scores in [0, 1].
DEPTH_TIE_BREAK = 1e-4
#: Exploit mode ranks only cells whose antipodal score reaches this. In the shipped exploration
#: set the grasps below it succeeded 31-42 % of the time (>= 51 % above), and they are 7 % of its
#: trials, too few for the decision model to rank them: left in, they are where it is most
#: overconfident (most of its executed picks in the simulator had scores below 0.5).
MIN_ANTIPODAL = 0.3
#: Exploit mode weighs a seed's cells by 1 / (1 + (d / CENTROID_SCALE)^2), d the horizontal
#: distance (m) from the grasp point to its segment's centroid: the farther off the centre, the
#: more torque gravity puts on the grasp while lifting. Off-centre grasps on long objects were
#: the decision model's most common failure in the simulator (its input is a local
#: neighbourhood: it cannot see where the object's centre is). 0 turns the weight off.
CENTROID_SCALE = 0.06
#: Exploit mode with a decision model weighs each cell by min(1, s / ANTIPODAL_SCALE), s its
#: antipodal score. In the shipped exploration set the success rate climbs with s up to about
#: 0.6 and is flat above it (0.3-0.4: 51 %, 0.4-0.5: 60 %, >= 0.6: 62-69 %); the raw-point
#: model cannot read s off its input, and in closed-loop clutter a third of its picks had
#: s < 0.4 and failed 2-3 times as often as those above 0.6 (README). 0 turns it off.
ANTIPODAL_SCALE = 0.6
#: Exploit mode with a decision model returns only grasps whose ranking score (the model's
#: success probability times the lever-arm and antipodal weights) reaches this by default:
#: below it the model predicts a failure, and trying one costs the cell more time than
#: stopping, pushing or asking for help. In the simulator it raised success per trial by
#: 3.5-4.8 points for 1-3 % fewer picks and more picks per hour (README). A request's
#: ``min_score`` overrides it, for either ranking; the antipodal prior's scores are not
#: probabilities and are not cut by default.
MIN_SCORE = 0.5


@dataclass
class PlanOptions:
    """Everything a request may set (DESIGN §9); defaults are the shipped behaviour."""

    hand: str | dict | Hand = "inspire"
    top_k: int = 10
    max_candidates: int = 500
    collision_check: bool = True
    grasp_types: list[str | int] | None = None
    mode: Mode = "exploit"
    augment: int = 0
    include_geometry: bool = False
    seed: int | None = None
    camera_pose: list | np.ndarray | None = None
    workspace: dict | Workspace | None = None
    num_seeds: int = 1024
    approach_distance: float = 0.10
    max_approach_angle: float = float(np.pi / 3)
    candidates_per_seed: int = 1
    min_antipodal: float = MIN_ANTIPODAL
    centroid_scale: float = CENTROID_SCALE
    antipodal_scale: float = ANTIPODAL_SCALE
    min_score: float | None = None  # None: MIN_SCORE with a decision model, else 0
    #: explore mode's grasp type per seed: "uniform" (the paper's random draw) or "uncertain"
    #: (drawn in proportion to the decision model's p·(1-p) at each type's best cell: active
    #: data collection). Library and simulator only; not a request field.
    explore_types: str = "uniform"

    def validate(self) -> None:
        checks = [
            (1 <= self.top_k <= 100, "top_k must be between 1 and 100"),
            (1 <= self.max_candidates <= 5000, "max_candidates must be between 1 and 5000"),
            (0 <= self.augment <= 10, "augment must be between 0 and 10"),
            (16 <= self.num_seeds <= 4096, "num_seeds must be between 16 and 4096"),
            (1 <= self.candidates_per_seed <= 960, "candidates_per_seed must be 1..960"),
            (0.0 <= self.approach_distance <= 0.3, "approach_distance must be 0..0.3 m"),
            (
                0.0 < self.max_approach_angle <= np.pi,
                "max_approach_angle must be in (0, pi] rad",
            ),
            (self.mode in ("exploit", "explore"), "mode must be 'exploit' or 'explore'"),
            (
                self.explore_types in ("uniform", "uncertain"),
                "explore_types must be 'uniform' or 'uncertain'",
            ),
            (0.0 <= self.min_antipodal <= 1.0, "min_antipodal must be in [0, 1]"),
            (0.0 <= self.centroid_scale <= 1.0, "centroid_scale must be 0..1 m"),
            (0.0 <= self.antipodal_scale <= 1.0, "antipodal_scale must be in [0, 1]"),
            (
                self.min_score is None or 0.0 <= self.min_score <= 1.0,
                "min_score must be in [0, 1]",
            ),
        ]
        for ok, msg in checks:
            if not ok:
                raise InvalidParameterError(msg)


@dataclass
class PlanResult:
    grasps: GraspArray
    hand: Hand
    timing_ms: dict[str, float]
    models: dict[str, str | None]
    request_id: str = field(default_factory=lambda: uuid.uuid4().hex)
    num_candidates: int = 0  # candidates that went to collision checking


@dataclass
class _Part:
    """One representation pass (the original cloud, or one augmented copy mapped back)."""

    rep: Representation
    back: np.ndarray  # (3,3) rotation from the pass's frame back to the cloud frame
    back_t: np.ndarray  # (3,)


class Planner:
    """Holds the models; `plan` is thread-safe (no state changes after construction)."""

    def __init__(
        self,
        representation: AnalyticRepresentation | None = None,
        weights_dir: Path | str | None = WEIGHTS_DIR,
    ):
        self.representation = representation or AnalyticRepresentation()
        self.weights_dir = Path(weights_dir) if weights_dir is not None else None
        self._decision: dict[str, DecisionPolicy | None] = {}
        # Weak keys: inline hands come and go with their cache, and an id() could be reused.
        self._feasibility: weakref.WeakKeyDictionary[Hand, FeasibilityTable] = (
            weakref.WeakKeyDictionary()
        )
        self._fingers: weakref.WeakKeyDictionary[Hand, np.ndarray] = weakref.WeakKeyDictionary()

    def feasibility(self, hand: Hand) -> FeasibilityTable:
        """The hand's pre-shape feasibility table (built on first use, then cached)."""
        table = self._feasibility.get(hand)
        if table is None:
            table = self._feasibility[hand] = FeasibilityTable(hand)
        return table

    def fingers(self, hand: Hand) -> np.ndarray:
        """(S,) bool: the hand's finger spheres (``collision.moving_spheres``), cached."""
        mask = self._fingers.get(hand)
        if mask is None:
            mask = self._fingers[hand] = collision.moving_spheres(hand)
        return mask

    def decision_for(self, hand: Hand) -> DecisionPolicy | None:
        """The shipped decision model of that hand, or None (then the antipodal prior ranks).

        Only the shipped profile itself gets the shipped model: an inline profile that borrows
        its name may differ in geometry or taxonomy.
        """
        if hand.name not in shipped_profiles() or get_hand(hand.name) is not hand:
            return None
        if hand.name not in self._decision:
            self._decision[hand.name] = self._load_decision(hand)
        return self._decision[hand.name]

    def _load_decision(self, hand: Hand) -> DecisionPolicy | None:
        if self.weights_dir is None or not (self.weights_dir / hand.name).is_dir():
            return None
        rep = self.representation
        model, card = load_checkpoint(
            self.weights_dir / hand.name,
            hand=hand.name,
            num_angles=rep.num_angles,
            num_depths=len(rep.depths),
            num_types=len(hand.grasp_types),
        )
        return DecisionPolicy(model, card)

    def plan(self, points, colors=None, **kwargs) -> PlanResult:
        """Plan grasps on one cloud. points: (N,3) metres, camera frame; colors (N,3) are
        accepted for API symmetry and unused by the analytic representation. See PlanOptions.
        """
        with single_threaded_blas():
            return self._plan(points, colors, **kwargs)

    def _plan(self, points, colors=None, **kwargs) -> PlanResult:
        opts = PlanOptions(**kwargs)
        opts.validate()
        timing: dict[str, float] = {}
        clock = _Clock(timing)
        hand = _hand(opts.hand)
        rng = _rng(opts)
        workspace = opts.workspace
        if isinstance(workspace, dict):
            workspace = Workspace.from_bounds(workspace.get("min"), workspace.get("max"))
        scene = preprocess(points, camera_pose=opts.camera_pose, workspace=workspace, rng=rng)
        clock.lap("preprocess")
        grasps, decision, parts, cells, scores, centroids = self._candidates(
            scene, hand, opts, rng, clock
        )
        num_candidates = len(grasps)
        if opts.collision_check and len(grasps):
            cs = collision.build_collision_scene(scene)
            grasps = self._collision(cs, hand, grasps, opts, clock)
            if len(grasps) < opts.top_k and opts.mode == "exploit":
                grasps, more = self._second_pass(
                    cs, hand, grasps, parts, cells, scores, centroids, opts, clock
                )
                num_candidates += more
        else:
            grasps = grasps.sorted().nms()
            grasps = grasps.take(np.arange(min(len(grasps), opts.top_k)))
            clock.lap("nms")
        timing["total"] = float(sum(timing.values()))
        models = {
            "representation": self.representation.name,
            "decision": decision.name if decision is not None else None,
            "ranking": (
                "explore"
                if opts.mode == "explore"
                else ("decision-model" if decision is not None else "antipodal-prior")
            ),
        }
        return PlanResult(grasps, hand, timing, models, num_candidates=num_candidates)

    def candidates(self, scene: SceneCloud, **kwargs) -> GraspArray:
        """The top-K candidates of a preprocessed scene before collision (for benchmarks)."""
        opts = PlanOptions(**kwargs)
        opts.validate()
        return self._candidates(scene, _hand(opts.hand), opts, _rng(opts), None)[0]

    def _candidates(self, scene, hand: Hand, opts: PlanOptions, rng, clock):
        allowed = _allowed_types(hand, opts.grasp_types)
        seeds = select_seeds(scene, opts.num_seeds, rng)
        uncertain = opts.mode == "explore" and opts.explore_types == "uncertain"
        decision = None if opts.mode == "explore" and not uncertain else self.decision_for(hand)
        if uncertain and decision is None:
            raise InvalidParameterError(
                f"explore_types='uncertain' needs a decision model for hand {hand.name!r}"
            )
        # exploit only: explore is the paper's policy (and how the shipped trials were collected)
        centroids = segment_centroids(scene, seeds) if opts.mode == "exploit" else None
        weight = None
        if centroids is not None and opts.centroid_scale > 0:
            weight = centroid_weight(scene, seeds, opts.centroid_scale, centroids=centroids)
        tau = _min_score(opts, decision)
        # seeds that cannot be candidates are not represented (pruning: exact)
        approach_ok = approach_test(scene.up, scene.camera_position, opts.max_approach_angle)
        parts = self._represent(
            scene, seeds, opts.augment, rng, hopeless_seeds(weight, tau), approach_ok
        )
        _lap(clock, "representation")
        cone = [_in_approach_cone(scene, p.rep, opts.max_approach_angle) for p in parts]
        table = self.feasibility(hand)
        use_antipodal = opts.mode == "exploit" and decision is not None and opts.antipodal_scale > 0
        antipodal = [
            antipodal_weight(p.rep.scores, opts.antipodal_scale) if use_antipodal else None
            for p in parts
        ]
        scores = [
            _cell_scores(
                p.rep,
                hand,
                allowed,
                decision,
                opts.mode,
                rng,
                ok,
                table,
                scene.raw_points,
                opts.min_antipodal,
                ceiling=score_ceiling(weight, aw, p.rep.scores.shape) if tau > 0 else None,
                tau=tau,
            )
            for p, ok, aw in zip(parts, cone, antipodal, strict=True)
        ]
        if weight is not None:
            scores = [s * weight[:, None, None, None] for s in scores]  # parts share the seeds
        if use_antipodal:
            scores = [s * aw[..., None] for s, aw in zip(scores, antipodal, strict=True)]
        if tau > 0:
            # zeroed cells are never candidates, in either collision pass
            scores = [np.where(s >= tau, s, 0.0).astype(np.float32) for s in scores]
        cells = [
            _top_cells(s, opts.max_candidates, i, opts.candidates_per_seed)
            for i, s in enumerate(scores)
        ]
        _lap(clock, "decision")
        grasps = _best(_candidates(parts, cells, scores, hand, opts.approach_distance), opts)
        if centroids is not None:  # scores are unchanged: turning the kept ones is enough
            grasps = thumb_side(grasps, centroids)
        _lap(clock, "candidates")
        return grasps, decision, parts, cells, scores, centroids

    def _represent(
        self, scene: SceneCloud, seeds, augment: int, rng, skip=None, approach_ok=None
    ) -> list[_Part]:
        """The representation passes; ``skip`` (M,) bool and ``approach_ok`` (the cone, for
        the original cloud's pass): seeds not computed (``AnalyticRepresentation.represent``)."""
        rep = self.representation.represent(
            scene.points, scene.normals, seeds, tree=scene.tree, skip=skip, approach_ok=approach_ok
        )
        parts = [_Part(rep, np.eye(3), np.zeros(3))]
        for _ in range(augment):
            parts.append(self._augmented(scene, seeds, rng, skip))
        return parts

    def _augmented(self, scene: SceneCloud, seeds, rng, skip=None) -> _Part:
        """The paper's augmentation: represent a randomly moved copy, then map it back."""
        R = Rotation.from_rotvec(rng.normal(0, 0.25, 3)).as_matrix()
        t = rng.uniform(-0.05, 0.05, 3)
        pts = (scene.points @ R.T + t).astype(np.float32)
        nrm = (scene.normals @ R.T).astype(np.float32)
        rep = self.representation.represent(pts, nrm, seeds, skip=skip)
        rep.points = scene.points[rep.seed_index].copy()
        rep.views = (rep.views @ R).astype(np.float32)
        return _Part(rep, R.T, -R.T @ t)

    def _collision(
        self, cs, hand, grasps: GraspArray, opts: PlanOptions, clock, kept: GraspArray | None = None
    ) -> GraspArray:
        """Collision-free, non-suppressed, exactly verified grasps, best first (≤ top_k).

        All candidates get the batched final-pose check; then, in score order, the survivors
        get the corridor check in chunks and NMS against the grasps already accepted, and only
        a grasp about to be accepted pays for the exact check. This is NMS over the free set,
        without checking corridors or exact geometry of grasps that would be suppressed anyway.
        ``cs``: the scene's ``collision.CollisionScene``; ``kept``: grasps accepted by an earlier
        pass, which suppress and count towards top_k (they are not returned again).
        """
        centers, radii = collision.posed_spheres(hand, grasps.q_preshape, grasps.wrist)
        hit = collision.sets_collide(cs, centers, radii)
        if opts.mode == "exploit":  # explore stays the paper's policy, as the trials were taken
            hit |= collision.unseen_fingers(cs, centers, radii, self.fingers(hand))
        order = np.flatnonzero(~hit)[np.argsort(-grasps.score[~hit], kind="stable")]
        free, centers = grasps.take(order), centers[order]
        clock.lap("collision")
        accepted: list[int] = []
        # the antipodal floor again, on contacts re-measured on the raw points (exploit only)
        check_contacts = opts.mode == "exploit" and opts.min_antipodal > 0
        budget = opts.top_k - (len(kept) if kept is not None else 0)
        near_t = [] if kept is None else list(kept.translation)
        near_R = [] if kept is None else list(kept.rotation)
        for start in range(0, len(free), _CHUNK):
            if len(accepted) >= budget:
                break
            chunk = np.arange(start, min(start + _CHUNK, len(free)))
            posed = collision.PosedHands(
                collision.posed_primitives(hand, free.q_preshape[chunk], free.wrist[chunk]),
                centers[chunk],
                radii,
            )
            approach = free.rotation[chunk, :, 0]
            corridor_hit = collision.corridor_hits(cs, posed, approach, opts.approach_distance)
            clock.lap("collision")
            for i in np.flatnonzero(~corridor_hit):
                j = int(chunk[i])
                if _suppressed(free.translation[j], free.rotation[j], near_t, near_R):
                    continue
                clock.lap("nms")
                if check_contacts and not self._contacts_hold(
                    cs.scene, free, j, opts.min_antipodal
                ):
                    clock.lap("verify")
                    continue
                if collision.verify_one(cs, posed, int(i), approach[i], opts.approach_distance):
                    accepted.append(j)
                    near_t.append(free.translation[j])
                    near_R.append(free.rotation[j])
                clock.lap("verify")
                if len(accepted) >= budget:
                    break
        result = free.take(np.asarray(accepted, np.int64))
        result.collision_free[:] = True
        clock.lap("nms")
        return result

    def _contacts_hold(self, scene, grasps: GraspArray, j: int, floor: float) -> bool:
        """Grasp j's contacts, re-measured on the raw points (``contact_friction``: the
        observed normal where the surface runs on past a contact, else the outline's slope),
        score at least ``floor``; a side too sparsely observed to fit keeps its
        representation score."""
        rep = self.representation
        t, R, depth = grasps.translation[j], grasps.rotation[j], float(grasps.depth[j])
        reach = np.sqrt(
            (max(abs(rep.x_min), depth) + RUNS_ON_TOLERANCE[1]) ** 2
            + (0.5 * float(grasps.width[j]) + RUNS_ON[1]) ** 2
            + (rep.finger_half_height + OUTLINE_HALF_WINDOW) ** 2
        )
        voxels = np.asarray(scene.tree.query_ball_point(t, reach + scene.voxel_size), np.int64)
        voxels = voxels[~scene.on_plane[voxels]]  # the support is not a contact
        raw = scene.raw_indices_in_voxels(voxels)
        mu = contact_friction(
            scene.raw_points[raw],
            scene.normals[scene.raw_voxel[raw]],
            t,
            R,
            depth,
            rep.x_min,
            rep.finger_half_height,
        )
        return not bool(np.any(friction_score(mu[np.isfinite(mu)]) < floor))

    def _second_pass(self, cs, hand, first, parts, cells, scores, centroids, opts, clock):
        """(grasps, candidates checked): the first pass's collision-free grasps topped up from
        the seeds' next cells. Each seed's best cell collided (a flat object on the table, a
        crowded corner), but its other angles, depths and types may not. Not in explore mode:
        the paper's policy tries one drawn type per seed."""
        more = _candidates(
            parts, _next_cells(scores, cells, opts), scores, hand, opts.approach_distance
        )
        more = thumb_side(_best(more, opts), centroids)
        if len(more) == 0:
            return first, 0
        grasps = GraspArray.concatenate(
            [first, self._collision(cs, hand, more, opts, clock, first)]
        )
        return grasps.sorted(), len(more)


#: Survivors of the final-pose check whose corridors are checked at once.
_CHUNK = 32


def _min_score(opts: PlanOptions, decision) -> float:
    """The exploit-mode score threshold in force (0 in explore mode)."""
    if opts.mode != "exploit":
        return 0.0
    if opts.min_score is not None:
        return float(opts.min_score)
    return MIN_SCORE if decision is not None else 0.0


def _best(grasps: GraspArray, opts: PlanOptions) -> GraspArray:
    """The ``max_candidates`` best-scored candidates, best first (stable)."""
    return grasps.sorted().take(np.arange(min(len(grasps), opts.max_candidates)))


#: Cells per seed the second collision pass may take (the first takes candidates_per_seed).
SECOND_PASS_PER_SEED = 8


def _next_cells(
    scores: list[np.ndarray], cells: list[np.ndarray], opts: PlanOptions
) -> list[np.ndarray]:
    """Per part, the next best cells (rows [part, m, a, d, c]) after the first pass's
    ``cells``: up to ``SECOND_PASS_PER_SEED`` per seed, ``max_candidates`` in all."""
    out = []
    for i, (s, c) in enumerate(zip(scores, cells, strict=True)):
        rest = s.copy()
        rest[c[:, 1], c[:, 2], c[:, 3], c[:, 4]] = 0.0
        per_seed = max(SECOND_PASS_PER_SEED, opts.candidates_per_seed)
        out.append(_top_cells(rest, opts.max_candidates, i, per_seed))
    return out


def _suppressed(
    t: np.ndarray,
    R: np.ndarray,
    kept_t: list[np.ndarray],
    kept_R: list[np.ndarray],
    translation: float = 0.02,
    rotation: float = np.deg2rad(30.0),
) -> bool:
    """A grasp at t (3,), R (3,3) lies within `translation` (m) and `rotation` (rad) of a kept
    one (kept_t, kept_R: their translations and rotations; the rule of GraspArray.nms)."""
    if not kept_t:
        return False
    d = np.linalg.norm(np.asarray(kept_t) - t, axis=1)
    tr = np.einsum("kab,ab->k", np.asarray(kept_R), R)
    ang = np.arccos(np.clip((tr - 1) / 2, -1, 1))
    return bool(np.any((d < translation) & (ang < rotation)))


def _hand(spec) -> Hand:
    """A Hand from a Hand, a shipped name or path (get_hand caches names), or an inline
    profile mapping (cached by content: building a hand's pre-shape tables takes seconds)."""
    if isinstance(spec, Hand):
        return spec
    if isinstance(spec, dict):
        return resolve_inline_hand(spec)
    return get_hand(spec)


@functools.lru_cache(maxsize=16)
def _inline_hand(key: str) -> Hand:
    return get_hand(json.loads(key))


def resolve_inline_hand(profile: dict) -> Hand:
    """The Hand of an inline profile mapping, built once per distinct content."""
    try:
        key = json.dumps(profile, sort_keys=True)
    except (TypeError, ValueError):
        return get_hand(profile)  # not JSON-able: let validation report it
    return _inline_hand(key)


def _rng(opts: PlanOptions) -> np.random.Generator:
    """Exploit is deterministic by default (seed 0); explore draws fresh types unless seeded."""
    if opts.seed is not None:
        return np.random.default_rng(opts.seed)
    return np.random.default_rng() if opts.mode == "explore" else np.random.default_rng(0)


def _lap(clock, name: str) -> None:
    if clock is not None:
        clock.lap(name)


class FeasibilityTable:
    """Which (type, width, depth) a hand can pre-shape, as a lookup table, so candidate
    selection never spends its budget on cells the hand cannot take.

    Built once per hand from `Hand.grasp_configuration` on a 1 mm width grid: for each type
    and width bin, the deepest feasible depth (m), -inf where the width is unreachable.
    """

    STEP = 0.001

    def __init__(self, hand: Hand):
        C = len(hand.grasp_types)
        widths = np.arange(0.0, hand.max_width + 2 * self.STEP, self.STEP)
        c = np.repeat(np.arange(C), len(widths))
        w = np.tile(widths, C)
        cfg = hand.grasp_configuration(c, w, np.zeros_like(w))
        depth = getattr(cfg, "max_depth", None)
        depth = np.full(len(w), np.inf) if depth is None else np.asarray(depth, np.float64)
        self.max_depth = np.where(cfg.feasible, depth, -np.inf).reshape(C, len(widths))

    def feasible(self, widths: np.ndarray, depths: np.ndarray) -> np.ndarray:
        """widths (...,) m and depths (...,) m → (..., C) bool. Widths round up to the next
        bin, like the hand's own table, so a feasible cell stays feasible."""
        idx = np.clip(
            np.ceil(widths / self.STEP - 1e-6).astype(np.int64), 0, self.max_depth.shape[1] - 1
        )
        return self.max_depth.T[idx] >= depths[..., None] + 1e-6


class _Clock:
    def __init__(self, timing: dict[str, float]):
        self.timing = timing
        self.t = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.timing[name] = self.timing.get(name, 0.0) + (now - self.t) * 1000.0
        self.t = now


def _allowed_types(hand: Hand, grasp_types) -> np.ndarray:
    """(C,) bool mask of the types a request allows."""
    mask = np.zeros(len(hand.grasp_types), bool)
    if grasp_types is None:
        mask[:] = True
    else:
        if len(grasp_types) == 0:
            raise InvalidParameterError("grasp_types, when given, must name at least one type")
        for t in grasp_types:
            mask[hand.type_index(t)] = True
    return mask


def type_prior(hand: Hand, widths: np.ndarray, depth_index: np.ndarray, num_depths: int):
    """The documented rule that picks a grasp type before a decision model exists.

    widths (…) m, depth_index (…) int → (…, C) weights in (0,1]. More opposing fingers for
    wider grasps (one per ~2.5 cm of width: < 3 cm pinch, < 5 cm tripod, < 7 cm thumb + 3,
    else thumb + 4), and a shallower wrap for deeper grasps (depth index mapped linearly and
    inversely onto the wrap levels): a wrap type holds its palm a fixed distance behind the
    contacts, so only at shallow depths does the palm stay clear of the object, while
    fingertips reach deep. Each step away from that type costs 5 %, so collision can fall back
    on a neighbouring type.
    """
    n_fingers = np.array([len(t.fingers) - 1 for t in hand.grasp_types], np.float32)
    wrap = np.array([t.wrap for t in hand.grasp_types], np.float32)
    want_f = np.clip(np.searchsorted([0.03, 0.05, 0.07], widths, side="right") + 1, 1, None)
    want_f = np.minimum(want_f, n_fingers.max())
    want_w = wrap.max() - np.rint(depth_index * wrap.max() / max(num_depths - 1, 1))
    dist = np.abs(n_fingers - want_f[..., None]) + np.abs(wrap - want_w[..., None])
    return (1.0 - 0.05 * dist).astype(np.float32)


def segment_centroids(scene: SceneCloud, seed_index: np.ndarray) -> np.ndarray:
    """(M,3) float64 centroid (m, cloud frame) of each seed's object segment
    (``preprocess.object_segments``); NaN for a seed on no segment (the table, a stray)."""
    labels = object_segments(scene)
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
    grasp's friction and closing are sound (``ANTIPODAL_SCALE``); scale > 0."""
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
    of the palm, outside the hand (README, "Thumb side", has the measurements). The thumb's
    side is where the wrist frame's +y points (DESIGN §4); the grasp plane holds the approach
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


def _in_approach_cone(scene: SceneCloud, rep: Representation, max_angle: float) -> np.ndarray:
    """(M,) bool: the seed's approach lies within max_angle (rad) of straight down (world
    gravity when the camera pose is known) or, without a pose, of the camera's viewing ray:
    the directions an arm above the scene reaches without dragging its wrist over the table.
    """
    return approach_test(scene.up, scene.camera_position, max_angle)(rep.points, rep.views)


def _cell_scores(
    rep: Representation,
    hand: Hand,
    allowed,
    decision,
    mode: str,
    rng,
    seed_ok: np.ndarray,
    table: FeasibilityTable,
    raw_points: np.ndarray,
    min_antipodal: float,
    ceiling: np.ndarray | None = None,
    tau: float = 0.0,
) -> np.ndarray:
    """(M,A,D,C) ranking score per cell; 0 where the parallel grasp is infeasible, the hand
    cannot pre-shape that type at that width and depth, or the seed's approach is outside the
    cone (seed_ok (M,) False), and in exploit mode where the antipodal score is below
    ``min_antipodal``. raw_points (R,3): the observed cloud, for a decision model that reads
    raw neighbourhoods (the shipped Inspire model) instead of the representation. ceiling
    (M,A,D), tau: the exploit score bound and threshold (``pruning.model_rows``): the decision
    model runs only on rows whose cells can reach tau."""
    M, A, D = rep.scores.shape
    C = len(hand.grasp_types)
    depth = np.broadcast_to(rep.depths[None, None, :], rep.widths.shape)
    valid = (rep.scores > 0)[..., None] & allowed[None, None, None, :]
    valid &= seed_ok[:, None, None, None]
    valid &= table.feasible(rep.widths, depth)
    if M == 0:
        return np.zeros((0, A, D, C), np.float32)
    if mode == "explore":
        if decision is None:  # the paper's data-collection policy: a random allowed type
            types = rng.choice(np.flatnonzero(allowed), size=M)
        else:
            types = _uncertain_types(decision, rep, hand, raw_points, valid, rng)
        return _explore_cells(valid, rep.scores, types, rng)
    valid &= (rep.scores >= min_antipodal)[..., None]
    if decision is not None:
        needed = model_rows(valid, ceiling, tau)  # (M,A): rows of cells the ranking can use
        rows = np.flatnonzero(needed.any(axis=1))  # seeds worth a forward pass
        score = np.zeros((M, A, D, C), np.float32)
        if len(rows):
            inputs = _decision_input(decision, rep, hand, raw_points, rows)
            score[rows] = decision.predict(inputs, needed=needed[rows])
    else:
        d_idx = np.broadcast_to(np.arange(D)[None, None, :], (M, A, D))
        score = rep.scores[..., None] * type_prior(hand, rep.widths, d_idx, D)
        # Ties (saturated scores) go to the deeper cell: more of the fingers holds the object.
        score = score * (1.0 - DEPTH_TIE_BREAK * (D - 1 - d_idx))[..., None]
    return np.where(valid, score, 0.0).astype(np.float32)


def _explore_cells(valid: np.ndarray, scores: np.ndarray, types: np.ndarray, rng) -> np.ndarray:
    """(M,A,D,C) explore-mode scores: per seed, the drawn type ``types`` (M,) (-1: none) at
    its best cell by antipodal score ``scores`` (M,A,D), scored by it; 0 elsewhere.

    Scores saturate at 1 on many cells of a seed, so ties are broken at random: a first-index
    argmax would always pick angle 0 at the shallowest depth. Among tied cells the deepest
    depth goes first (as in exploit): more finger holds."""
    M, A, D, C = valid.shape
    m = np.arange(M)
    cand = np.where(valid[m, :, :, np.maximum(types, 0)] & (types >= 0)[:, None, None], scores, 0.0)
    best = cand.reshape(M, -1).max(axis=1)
    tied = (cand >= best[:, None, None] - 1e-6) & (cand > 0)
    deepest = np.where(tied, np.arange(D)[None, None, :], -1).max(axis=(1, 2))
    tied &= np.arange(D)[None, None, :] == deepest[:, None, None]
    pick = np.where(tied, rng.random(cand.shape), -1.0).reshape(M, -1).argmax(axis=1)
    a, d = np.unravel_index(pick, (A, D))
    out = np.zeros((M, A, D, C), np.float32)
    out[m, a, d, np.maximum(types, 0)] = cand[m, a, d]
    return out


def _uncertain_types(
    decision, rep: Representation, hand: Hand, raw_points: np.ndarray, valid: np.ndarray, rng
) -> np.ndarray:
    """(M,) int: per seed, a grasp type drawn in proportion to the decision model's
    uncertainty p·(1-p) at that type's best cell (highest antipodal score, then the deepest);
    -1 where no type has a valid cell. Active data collection: trials go where the model
    cannot yet tell success from failure, not where it is already sure."""
    M, A, D, C = valid.shape
    needed = valid.any(axis=(2, 3))  # (M,A)
    rows = np.flatnonzero(needed.any(axis=1))
    types = np.full(M, -1, np.int64)
    if len(rows) == 0:
        return types
    p = decision.predict(
        _decision_input(decision, rep, hand, raw_points, rows), needed=needed[rows]
    )
    v = valid[rows]  # (R,A,D,C)
    # best cell per type: antipodal score first, the deeper depth on ties
    key = np.where(v, rep.scores[rows][..., None] + 1e-3 * np.arange(D)[None, None, :, None], -1)
    flat = key.reshape(len(rows), A * D, C).argmax(axis=1)  # (R,C)
    a, d = np.divmod(flat, D)
    r = np.arange(len(rows))[:, None]
    c = np.arange(C)[None, :]
    prob = p[r, a, d, c].astype(np.float64)
    w = np.where(v.any(axis=(1, 2)), prob * (1.0 - prob), 0.0)  # (R,C)
    total = w.sum(axis=1)
    cdf = np.cumsum(w, axis=1) / np.where(total > 0, total, 1.0)[:, None]
    drawn = np.minimum((cdf < rng.random((len(rows), 1))).sum(axis=1), C - 1)
    types[rows] = np.where(total > 0, drawn, -1)
    return types


def _decision_input(
    decision, rep: Representation, hand: Hand, raw_points: np.ndarray, rows: np.ndarray
):
    """What the decision model reads for the seeds ``rows`` (R,): their representation
    features (R,A,D,2), for a ``"points"`` model their raw neighbourhoods (R,K,3) in their
    angle-0 grasp frames, for a ``"both"`` model the two joined (``features.joint_inputs``)."""
    features = rep.features()[rows]
    if not needs_points(decision.input):
        return features
    frames = grasp_rotation(rep.views[rows], np.zeros(len(rows), np.float32))
    local = seed_neighbourhoods(raw_points, rep.points[rows], frames, hand.max_width)
    return model_inputs(decision.input, features, local)


def _top_cells(scores: np.ndarray, k: int, part_index: int, per_seed: int) -> np.ndarray:
    """(K',5) int rows [part, m, a, d, c] of the k best positive cells, at most `per_seed`
    from any one seed.

    Without the cap the best few seeds fill the budget with near-identical grasps (a seed
    scores ~1 at many angles, depths and types), and one badly placed seed fails them all.
    """
    M = scores.shape[0]
    if M == 0:
        return np.zeros((0, 5), np.int64)
    flat = scores.reshape(M, -1)
    p = min(per_seed, flat.shape[1])
    best = np.argpartition(-flat, p - 1, axis=1)[:, :p]  # (M,p) cell indices per seed
    m = np.repeat(np.arange(M), p)
    cell = best.reshape(-1)
    val = flat[m, cell]
    keep = np.flatnonzero(val > 0)
    if len(keep) > k:
        keep = keep[np.argpartition(-val[keep], k - 1)[:k]]
    a, d, c = np.unravel_index(cell[keep], scores.shape[1:])
    return np.stack([np.full_like(a, part_index), m[keep], a, d, c], axis=1)


def _candidates(
    parts: list[_Part],
    cells: list[np.ndarray],
    scores: list[np.ndarray],
    hand: Hand,
    approach_distance: float,
) -> GraspArray:
    """Multi-finger grasps for the selected cells, infeasible widths dropped.

    They share R, t, w with the parallel grasp (m, a, d); the grasp type c sets the wrist
    offset and the postures. cells: per part (K,5) rows [part, m, a, d, c]; scores: per part
    (M,A,D,C) cell scores.
    """
    out = []
    for part, cell, score in zip(parts, cells, scores, strict=True):
        if len(cell) == 0:
            continue
        _, m, a, d, c = cell.T
        rep = part.rep
        R = (part.back @ rep.rotations()[m, a]).astype(np.float32)
        width = rep.widths[m, a, d]
        cfg = hand.grasp_configuration(c, width, rep.depths[d])
        wrist = frame_pose(R, rep.points[m]) @ cfg.wrist_in_grasp
        pre = wrist.copy()
        pre[:, :3, 3] -= approach_distance * R[:, :, 0]
        g = GraspArray(
            score=score[m, a, d, c],
            antipodal_score=rep.scores[m, a, d],
            type_index=c,
            angle_index=a,
            depth_index=d,
            seed=m,
            width=width,
            depth=rep.depths[d].astype(np.float32),
            rotation=R,
            translation=rep.points[m],
            wrist=wrist,
            pregrasp=pre,
            q_preshape=cfg.q_preshape,
            q_grasp=cfg.q_grasp,
            collision_free=np.zeros(len(m), bool),
            features=rep.features()[m],
        )
        out.append(g.take(np.asarray(cfg.feasible, bool)))
    if not out:
        return _empty(hand, parts[0].rep)
    return GraspArray.concatenate(out)


def _empty(hand: Hand, rep: Representation) -> GraspArray:
    """A GraspArray with no rows but the right trailing shapes."""
    J = len(hand.joint_names)
    A, D = rep.scores.shape[1:]
    f32, i64 = np.float32, np.int64
    return GraspArray(
        score=np.zeros(0, f32),
        antipodal_score=np.zeros(0, f32),
        type_index=np.zeros(0, i64),
        angle_index=np.zeros(0, i64),
        depth_index=np.zeros(0, i64),
        seed=np.zeros(0, i64),
        width=np.zeros(0, f32),
        depth=np.zeros(0, f32),
        rotation=np.zeros((0, 3, 3), f32),
        translation=np.zeros((0, 3), f32),
        wrist=np.zeros((0, 4, 4)),
        pregrasp=np.zeros((0, 4, 4)),
        q_preshape=np.zeros((0, J), f32),
        q_grasp=np.zeros((0, J), f32),
        collision_free=np.zeros(0, bool),
        features=np.zeros((0, A, D, 2), f32),
    )


__all__ = [
    "Planner",
    "PlanOptions",
    "PlanResult",
    "centroid_weight",
    "segment_centroids",
    "thumb_side",
    "type_prior",
]
