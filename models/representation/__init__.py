"""multigrasp.models.representation: circular antipodal representations (docs/design.md §5)."""

from .analytic import AnalyticRepresentation, contact_friction, friction_score
from .base import DEPTHS, NUM_ANGLES, Representation, grasp_angles, grasp_rotation

__all__ = [
    "DEPTHS",
    "NUM_ANGLES",
    "AnalyticRepresentation",
    "Representation",
    "contact_friction",
    "friction_score",
    "grasp_angles",
    "grasp_rotation",
]
