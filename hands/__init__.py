"""multigrasp.hands: hand profiles, kinematics, grasp-type taxonomy, posed collision geometry.

``get_hand("inspire")`` is the entry point; see ``hand.py`` for the frames and conventions.
"""

from .hand import COVER_TOLERANCE, GraspConfiguration, Hand, get_hand
from .profile import HandProfile, load_profile, shipped_profiles
from .taxonomy import GraspType

__all__ = [
    "COVER_TOLERANCE",
    "GraspConfiguration",
    "GraspType",
    "Hand",
    "HandProfile",
    "get_hand",
    "load_profile",
    "shipped_profiles",
]
