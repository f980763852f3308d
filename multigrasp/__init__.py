"""multigrasp: grasp planning for multi-finger hands from one partial-view point cloud.

The package is assembled from the repository's top-level folders (see pyproject's
``package-dir``): ``planning/`` is ``multigrasp.planning``, ``service/`` is
``multigrasp.service``, ``hands/`` is ``multigrasp.hands``, ... (docs/design.md, "Layout").

The library's stable entry points resolve lazily, so ``import multigrasp.client`` never pulls
in torch, Open3D or MuJoCo::

    from multigrasp import Planner, plan_response
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: name -> module that defines it; imported on first attribute access (PEP 562).
_LAZY = {
    "Planner": "multigrasp.planning.pipeline",
    "PlanResult": "multigrasp.planning.pipeline",
    "plan_response": "multigrasp.planning.response",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'multigrasp' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this hook
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
