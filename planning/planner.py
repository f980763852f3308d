"""Compatibility module: the planner now lives in ``planning.pipeline`` (the stage lists),
``planning.options`` (the options), ``planning.ranking`` (the ranking terms) and
``planning.stages`` (one module per stage); see docs/pipeline.md. These names stay
importable from here."""

from __future__ import annotations

from multigrasp.hands.feasibility import FeasibilityTable
from multigrasp.planning.candidates import SECOND_PASS_PER_SEED
from multigrasp.planning.cells import DEPTH_TIE_BREAK, type_prior
from multigrasp.planning.options import (
    ANTIPODAL_SCALE,
    CENTROID_SCALE,
    MIN_ANTIPODAL,
    MIN_SCORE,
    Mode,
    PlanOptions,
)
from multigrasp.planning.pipeline import Planner, PlanResult, resolve_inline_hand
from multigrasp.planning.ranking import (
    antipodal_weight,
    centroid_weight,
    segment_centroids,
    thumb_side,
)

__all__ = [
    "ANTIPODAL_SCALE",
    "CENTROID_SCALE",
    "DEPTH_TIE_BREAK",
    "MIN_ANTIPODAL",
    "MIN_SCORE",
    "SECOND_PASS_PER_SEED",
    "FeasibilityTable",
    "Mode",
    "PlanOptions",
    "PlanResult",
    "Planner",
    "antipodal_weight",
    "centroid_weight",
    "resolve_inline_hand",
    "segment_centroids",
    "thumb_side",
    "type_prior",
]
