"""The planner as a list of stages (docs/pipeline.md).

``Planner.plan`` makes one :class:`~multigrasp.planning.context.PlanContext`, picks the stage
list of the request's mode and runs it; the pipeline times every stage itself (``timing_ms``
holds one entry per stage name, plus ``total``). Exploit and explore are two lists:

* exploit: preprocess → seeds → representation → decision (model or antipodal prior, with
  the antipodal floor) → ranking (lever-arm and antipodal weights, confidence cut) →
  candidates (thumb side) → collision (unseen space) → verification (corridor, NMS, contact
  check, exact check) → second_pass → fallback → contacts → look_again → frame
* explore (the paper's data-collection policy): the same without any ranking term.

Without the collision check, ``nms`` replaces collision, verification and second_pass. A
stage is switched off by its option (``planning.ranking``) or replaced by passing another
list: ``Planner(stages={"exploit": [...]})``.
"""

from __future__ import annotations

import functools
import json
import time
import uuid
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from multigrasp.errors import InvalidParameterError
from multigrasp.hands.feasibility import FeasibilityTable
from multigrasp.hands.hand import Hand, get_hand
from multigrasp.hands.profile import shipped_profiles
from multigrasp.models.decision import WEIGHTS_DIR, DecisionPolicy, load_checkpoint
from multigrasp.models.representation.analytic import AnalyticRepresentation
from multigrasp.planning import collision
from multigrasp.planning.context import PlanContext
from multigrasp.planning.grasps import GraspArray
from multigrasp.planning.options import PlanOptions
from multigrasp.planning.preprocess import SceneCloud
from multigrasp.planning.stages import Stage
from multigrasp.planning.stages.candidates import Candidates
from multigrasp.planning.stages.collision import Collide
from multigrasp.planning.stages.contacts import ContactWidth
from multigrasp.planning.stages.decision import Decide, Explore
from multigrasp.planning.stages.fallback import Fallback
from multigrasp.planning.stages.frame import ToFrame
from multigrasp.planning.stages.look_again import LookAgain
from multigrasp.planning.stages.nms import NMS
from multigrasp.planning.stages.preprocess import Preprocess
from multigrasp.planning.stages.ranking import Rank
from multigrasp.planning.stages.representation import Represent
from multigrasp.planning.stages.second_pass import SecondPass
from multigrasp.planning.stages.seeds import Seeds
from multigrasp.planning.stages.verification import Verify
from multigrasp.planning.threads import single_threaded_blas


def exploit_stages(collision_check: bool = True, prune: bool = True) -> list[Stage]:
    """The exploit list: every ranking term in its place (each still obeys its option).
    ``prune``: the representation and the model skip what the ranking's weights and cut would
    zero anyway (``planning.pruning``: exact bounds, the same plans, less work)."""
    head: list[Stage] = [
        Preprocess(),
        Seeds(),
        Represent(prune=prune),
        Decide(prune=prune),
        Rank(),
        Candidates(),
    ]
    if not collision_check:
        return [*head, NMS(), ContactWidth(), LookAgain(), ToFrame()]
    collide, verify = Collide(), Verify()
    tail = [collide, verify, SecondPass(head[-1], collide, verify)]
    below = Fallback(lambda: [Candidates(), Collide(), Verify(), ContactWidth(), ToFrame()])
    return [*head, *tail, below, ContactWidth(), LookAgain(), ToFrame()]


def explore_stages(collision_check: bool = True) -> list[Stage]:
    """The explore list: the paper's policy, no ranking term (as the shipped trials were
    taken): no floor, weights, cut, thumb turn, unseen-space or contact check, second pass."""
    head: list[Stage] = [Preprocess(), Seeds(), Represent(), Explore(), Candidates(turn=None)]
    if not collision_check:
        return [*head, NMS(), ContactWidth(), LookAgain(), ToFrame()]
    return [*head, Collide(checks=()), Verify(checks=()), ContactWidth(), LookAgain(), ToFrame()]


#: mode -> (collision_check -> stage list); what ``Planner`` runs unless given its own.
STAGE_LISTS: dict[str, Callable[[bool], list[Stage]]] = {
    "exploit": exploit_stages,
    "explore": explore_stages,
}


@dataclass
class PlanResult:
    """One plan: the grasps (best first, in ``frame``), per-stage timings (ms), the models
    used, the counts behind the diagnostics and notes (deprecations) for the response."""

    grasps: GraspArray
    hand: Hand
    timing_ms: dict[str, float]
    models: dict[str, str | None]
    request_id: str = field(default_factory=lambda: uuid.uuid4().hex)
    num_candidates: int = 0  # candidates that went to collision checking
    counts: dict[str, Any] = field(default_factory=dict)
    frame: str = "camera"
    options: PlanOptions | None = None
    notes: list[str] = field(default_factory=list)
    #: collision-free grasps from below the confidence cut (``fallback`` > 0), best first
    fallback: GraspArray | None = None
    #: (3,) where a second view should look, in ``frame``: the mean of the object points the
    #: image border cuts, for an empty answer (``stages.look_again``); None otherwise
    look_again: np.ndarray | None = None


class Planner:
    """Holds what loads once (representation model, decision checkpoints, per-hand tables);
    ``plan`` is thread-safe (no state changes after construction but caches)."""

    def __init__(
        self,
        representation: AnalyticRepresentation | None = None,
        weights_dir: Path | str | None = WEIGHTS_DIR,
        stages: dict[str, Callable[[bool], Sequence[Stage]]] | None = None,
    ):
        self.representation = representation or AnalyticRepresentation()
        self.weights_dir = Path(weights_dir) if weights_dir is not None else None
        self.stage_lists = {**STAGE_LISTS, **(stages or {})}
        self._decision: dict[str, DecisionPolicy | None] = {}
        # Weak keys: inline hands come and go with their cache, and an id() could be reused.
        self._feasibility: weakref.WeakKeyDictionary[Hand, FeasibilityTable] = (
            weakref.WeakKeyDictionary()
        )
        self._fingers: weakref.WeakKeyDictionary[Hand, np.ndarray] = weakref.WeakKeyDictionary()

    # ------------------------------------------------------------------ per-hand resources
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

    # ------------------------------------------------------------------ planning
    def stages(self, options: PlanOptions) -> list[Stage]:
        """The stage list a plan with these options runs."""
        return list(self.stage_lists[options.mode](options.collision_check))

    def context(self, points, colors=None, **kwargs) -> PlanContext:
        """A fresh context for one plan (options validated, hand and models resolved)."""
        spec = kwargs.get("hand", "inspire")
        if isinstance(spec, Hand):
            kwargs = {**kwargs, "hand": spec.name}
        opts, notes = PlanOptions.parse(**kwargs)
        hand = spec if isinstance(spec, Hand) else resolve_hand(opts.hand)
        uses_model = opts.mode == "exploit" or opts.explore_types == "uncertain"
        ctx = PlanContext(
            options=opts,
            hand=hand,
            rng=_rng(opts),
            points=points,
            colors=colors,
            representation=self.representation,
            decision=self.decision_for(hand) if uses_model else None,
            feasibility=self.feasibility(hand),
            fingers=self.fingers(hand),
            allowed=allowed_types(hand, opts.grasp_types),
        )
        ctx.notes.extend(notes)
        return ctx

    def run(self, ctx: PlanContext, stages: Sequence[Stage]) -> PlanContext:
        """Run ``stages`` in order on ``ctx``, timing each (ms, summed by stage name); right
        after a stage, the ``ahead`` of the later stages that start after it."""
        for k, stage in enumerate(stages):
            t0 = time.perf_counter()
            stage.run(ctx)
            for later in stages[k + 1 :]:
                if getattr(later, "starts_after", None) == stage.name:
                    later.ahead(ctx)
            ms = (time.perf_counter() - t0) * 1000.0
            ctx.timing[stage.name] = ctx.timing.get(stage.name, 0.0) + ms
        return ctx

    def plan(self, points, colors=None, **kwargs) -> PlanResult:
        """Plan grasps on one cloud. points: (N,3) metres, camera frame; colors (N,3) are
        accepted for API symmetry and unused by the analytic representation. Keyword
        arguments: the fields of :class:`~multigrasp.planning.options.PlanOptions`."""
        ctx = self.context(points, colors, **kwargs)
        with single_threaded_blas():  # tiny BLAS products pay for a thread pool's wake-ups
            self.run(ctx, self.stages(ctx.options))
        timing = dict(ctx.timing)
        timing["total"] = float(sum(timing.values()))
        ctx.count("returned", len(ctx.grasps))
        return PlanResult(
            ctx.grasps,
            ctx.hand,
            timing,
            self.models(ctx),
            num_candidates=ctx.num_candidates,
            counts=dict(ctx.counts),
            frame=ctx.options.frame,
            options=ctx.options,
            notes=list(ctx.notes),
            fallback=ctx.fallback,
            look_again=ctx.look_again,
        )

    def models(self, ctx: PlanContext) -> dict[str, str | None]:
        """The ``models`` of the response: representation, decision, ranking."""
        decision = ctx.decision
        if ctx.options.mode == "explore":
            ranking = "explore"
        else:
            ranking = "decision-model" if decision is not None else "antipodal-prior"
        return {
            "representation": self.representation.name,
            "decision": decision.name if decision is not None else None,
            "ranking": ranking,
        }

    def candidates(self, scene: SceneCloud, **kwargs) -> GraspArray:
        """The top-K candidates of a preprocessed scene before collision (for benchmarks)."""
        ctx = self.context(scene.raw_points, **kwargs)
        ctx.scene = scene
        stages = self.stages(ctx.options)
        last = next(i for i, s in enumerate(stages) if s.name == "candidates")
        self.run(ctx, [s for s in stages[: last + 1] if s.name != "preprocess"])
        return ctx.candidates


def resolve_hand(spec) -> Hand:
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


def allowed_types(hand: Hand, grasp_types) -> np.ndarray:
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


def _rng(opts: PlanOptions) -> np.random.Generator:
    """Exploit is deterministic by default (seed 0); explore draws fresh types unless seeded."""
    if opts.seed is not None:
        return np.random.default_rng(opts.seed)
    return np.random.default_rng() if opts.mode == "explore" else np.random.default_rng(0)
