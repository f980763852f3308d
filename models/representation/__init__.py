"""multigrasp.models.representation: circular antipodal representation models (DESIGN §5)."""

from .analytic import AnalyticRepresentation, friction_score, outline_friction
from .base import DEPTHS, NUM_ANGLES, Representation, grasp_angles, grasp_rotation

__all__ = [
    "DEPTHS",
    "NUM_ANGLES",
    "AnalyticRepresentation",
    "Representation",
    "grasp_angles",
    "friction_score",
    "grasp_rotation",
    "outline_friction",
]
