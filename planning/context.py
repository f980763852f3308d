"""What one plan carries from stage to stage (docs/pipeline.md, "The context").

A :class:`PlanContext` is made per plan by ``Planner.plan`` and handed to each stage in turn;
each stage reads what earlier stages wrote and writes its own fields, never an earlier
stage's. Everything is in the cloud (camera) frame, metres, until the ``frame`` stage.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from multigrasp.hands.feasibility import FeasibilityTable
from multigrasp.hands.hand import Hand
from multigrasp.models.representation.base import Representation
from multigrasp.planning.grasps import GraspArray
from multigrasp.planning.options import PlanOptions
from multigrasp.planning.preprocess import SceneCloud
from multigrasp.planning.threads import background


@dataclass
class Part:
    """One representation pass: the original cloud, or one augmented copy mapped back."""

    rep: Representation
    back: np.ndarray  # (3,3) rotation from the pass's frame back to the cloud frame
    back_t: np.ndarray  # (3,)


@dataclass
class PlanContext:
    """The per-plan state. Fields are grouped by the stage that writes them."""

    # --- given (Planner.plan)
    options: PlanOptions
    hand: Hand
    rng: np.random.Generator
    points: np.ndarray  # (N,3) the cloud as received, camera frame, m
    representation: Any  # the representation model (AnalyticRepresentation)
    decision: Any  # the hand's DecisionPolicy in exploit (and explore 'uncertain'), else None
    feasibility: FeasibilityTable  # the hand's pre-shape table
    fingers: np.ndarray  # (S,) bool: the hand's finger spheres (collision.moving_spheres)
    allowed: np.ndarray  # (C,) bool: the grasp types the request allows
    colors: np.ndarray | None = None  # (N,3) in [0,1], unused by the analytic representation
    # --- preprocess
    scene: SceneCloud | None = None
    # --- seeds
    seeds: np.ndarray | None = None  # (M,) int indices into scene.points
    # --- representation
    parts: list[Part] = field(default_factory=list)
    # --- decision, then ranking: per part (M,A,D,C) float32 cell scores, 0 = not a candidate
    scores: list[np.ndarray] = field(default_factory=list)
    # --- ranking, when the confidence cut is on: the weighted scores the cut zeroed (0 elsewhere)
    below_cut: list[np.ndarray] = field(default_factory=list)
    # --- candidates
    cells: list[np.ndarray] = field(default_factory=list)  # per part (K,5) [part, m, a, d, c]
    candidates: GraspArray | None = None  # best first, at most max_candidates
    # --- collision (final pose): the survivors, best first, with their posed spheres
    collision_scene: Any = None  # collision.CollisionScene
    free: GraspArray | None = None
    free_centers: np.ndarray | None = None  # (K',S,3)
    radii: np.ndarray | None = None  # (S,)
    # --- verification (and the second pass, NMS without collision): the result, best first
    grasps: GraspArray | None = None
    num_candidates: int = 0  # candidates that went to collision checking, both passes
    # --- fallback: collision-free grasps from below the cut (options.fallback > 0), best first
    fallback: GraspArray | None = None
    # --- look_again: an empty answer's cut object points (mean (3,), cloud frame; then frame)
    look_again: np.ndarray | None = None
    # --- the pipeline: ms per stage; counts behind the diagnostics; notes for the response
    timing: dict[str, float] = field(default_factory=dict)
    counts: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    _memo: dict[str, Any] = field(default_factory=dict, repr=False)

    def count(self, name: str, value: Any) -> None:
        """Record a count for the diagnostics (plain Python numbers only)."""
        self.counts[name] = value.item() if isinstance(value, np.generic) else value

    def add_count(self, name: str, value: int) -> None:
        self.counts[name] = int(self.counts.get(name, 0)) + int(value)

    def memo(self, key: str, compute: Callable[[], Any]) -> Any:
        """``compute()``, once per plan: what several stages derive from the same inputs.
        Started ahead (:meth:`ahead`), it is that result, waited for."""
        if key not in self._memo:
            self._memo[key] = compute()
        value = self._memo[key]
        if isinstance(value, Future):
            value = self._memo[key] = value.result()
        return value

    def collect(self, key: str) -> Any:
        """What :meth:`ahead` started under ``key`` (waited for), or None if nothing was."""
        return self.memo(key, lambda: None)

    def ahead(self, key: str, compute: Callable[[], Any]) -> None:
        """Start ``memo(key, compute)`` now on a background thread (``threads.background``):
        a stage's work whose inputs are already there, overlapping the stages before it."""
        if key not in self._memo:
            self._memo[key] = background(compute)

    def seed_centroids(self) -> np.ndarray:
        """(M,3) centroid of each seed's object segment (``ranking.segment_centroids``),
        computed once for the scorers that need it (the parts share the seeds)."""
        from multigrasp.planning.ranking import segment_centroids

        return self.memo(
            "centroids",
            lambda: segment_centroids(self.scene, self.seeds, self.collect("segments")),
        )
