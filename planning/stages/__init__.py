"""The stages of a plan, one module each (docs/pipeline.md).

A stage is any object with a ``name`` (its key in ``timing_ms``) and ``run(ctx)`` that reads
the :class:`~multigrasp.planning.context.PlanContext` fields earlier stages wrote and writes
its own. A stage may also start part of its work early: with ``starts_after`` (the name of
an earlier stage) and ``ahead(ctx)``, the pipeline calls ``ahead`` right after that stage,
which starts work on a background thread (``ctx.ahead``) that ``run`` later collects
(``ctx.memo``). ``multigrasp.planning.pipeline`` lists them per mode; the array functions they call
live in the ``planning`` modules named after their concept (preprocess, cells, ranking,
candidates, collision, grasps).
"""

from __future__ import annotations

from typing import Protocol

from multigrasp.planning.context import PlanContext


class Stage(Protocol):
    """One step of the pipeline."""

    name: str

    def run(self, ctx: PlanContext) -> None: ...
