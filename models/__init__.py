"""multigrasp.models: representation model(s), decision model, checkpoints.

The decision model (torch) is imported lazily by ``multigrasp.models.decision`` users; this
package exposes the representation API, which other layers code against.
"""

from .representation import (
    DEPTHS,
    NUM_ANGLES,
    AnalyticRepresentation,
    Representation,
    grasp_angles,
    grasp_rotation,
)

__all__ = [
    "DEPTHS",
    "NUM_ANGLES",
    "AnalyticRepresentation",
    "Representation",
    "grasp_angles",
    "grasp_rotation",
]
