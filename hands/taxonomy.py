"""Grasp-type taxonomy: the 16 multi-finger types of the paper's mapping (precision -> power).

A type is a finger set (thumb + 1..4 opposing fingers) and a wrap level (where along the
fingers the contact sits: 0 fingertip, 1 distal pad, 2 middle phalanx, 3 full wrap with palm
contact). Each hand declares its own types in its profile YAML (``grasp_types``); this module
turns those declarations into ``GraspType`` records and provides the default 16-type table the
Inspire profile declares.
"""

from __future__ import annotations

from dataclasses import dataclass

from multigrasp.errors import UnknownGraspTypeError

from .profile import HandProfile

#: Opposing finger sets of the five-finger taxonomy, fewest first (the thumb is always used).
FINGER_SETS: dict[str, tuple[str, ...]] = {
    "pinch": ("index",),
    "tripod": ("index", "middle"),
    "thumb3": ("index", "middle", "ring"),
    "thumb4": ("index", "middle", "ring", "little"),
}
#: Wrap levels, shallowest first; the index is ``GraspType.wrap``.
WRAP_LEVELS: tuple[str, ...] = ("tip", "pad", "mid", "wrap")


@dataclass(frozen=True)
class GraspType:
    """One grasp type of a hand.

    Attributes:
        index: position in the hand's type list (the decision model's class ``c``).
        name: e.g. ``"pinch_tip"``, ``"tripod_pad"``, ``"thumb3_mid"``, ``"thumb4_wrap"``.
        fingers: the thumb first (grasp frame -y side), then the opposing fingers (+y side).
        wrap: contact level on the fingers, 0 = fingertip ... 3 = full wrap.
        thumb_rotation: the thumb-rotation joint's value (rad), None for thumbless hands.
        approach_angle: tilt (rad) of the approach direction from the wrist +z toward +x.
    """

    index: int
    name: str
    fingers: tuple[str, ...]
    wrap: int
    thumb_rotation: float | None
    approach_angle: float

    @property
    def thumb(self) -> str:
        return self.fingers[0]

    @property
    def opposing(self) -> tuple[str, ...]:
        return self.fingers[1:]


def grasp_types(profile: HandProfile) -> list[GraspType]:
    """The profile's declared grasp types, in declaration order."""
    return [
        GraspType(i, g.name, tuple(g.fingers), g.wrap, g.thumb_rotation, g.approach_angle)
        for i, g in enumerate(profile.grasp_types)
    ]


def type_index(types: list[GraspType], t: str | int) -> int:
    """Index of a type given by name or index; UnknownGraspTypeError if there is none."""
    if isinstance(t, (int,)) and not isinstance(t, bool):
        if 0 <= t < len(types):
            return int(t)
    elif isinstance(t, str):
        for g in types:
            if g.name == t:
                return g.index
    names = ", ".join(g.name for g in types)
    raise UnknownGraspTypeError(f"unknown grasp type {t!r}; this hand has: {names}")


def default_taxonomy(
    thumb_rotation: dict[str, float], approach_angle: tuple[float, ...]
) -> list[dict]:
    """The 16-type declaration (wrap-major, finger set minor) as profile ``grasp_types`` entries.

    Args:
        thumb_rotation: thumb-rotation joint value (rad) per finger-set name.
        approach_angle: approach tilt (rad) per wrap level.
    """
    return [
        {
            "name": f"{s}_{lv}",
            "fingers": ["thumb", *fs],
            "wrap": w,
            "thumb_rotation": thumb_rotation[s],
            "approach_angle": approach_angle[w],
        }
        for w, lv in enumerate(WRAP_LEVELS)
        for s, fs in FINGER_SETS.items()
    ]
