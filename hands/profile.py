"""Hand profiles: the pydantic schema of one hand, loaded from YAML (docs/design.md §6).

A profile is the single source of truth of a hand: its links (collision capsules and boxes in
each link's frame), the joint tree with limits and couplings, the actuators and their device
units, the fingers with one contact point per wrap level, the declared grasp types, and the
width range. Everything else (kinematics, grasp postures, collision geometry, MJCF) is derived.

Frames and units: metres and radians. Every link frame is expressed relative to its parent
link's frame; links that no joint moves are fixed to the **wrist frame** (origin at the arm
flange face, +z from the wrist toward the fingertips, +x the palm normal (the side the fingers
curl toward), +y = z × x).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from multigrasp.errors import ProfileError, UnknownHandError

PROFILE_DIR = Path(__file__).resolve().parent

Vec3 = tuple[float, float, float]
PositiveFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Name = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Origin(_Model):
    """A rigid transform: translation ``xyz`` (m) then URDF roll-pitch-yaw ``rpy`` (rad)."""

    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


class Capsule(_Model):
    """Segment ``a``–``b`` (m, link frame) swept by a sphere of ``radius`` (m)."""

    a: Vec3
    b: Vec3
    radius: PositiveFloat


class Box(_Model):
    """Box at ``center`` (m, link frame), rotated by ``rpy`` (rad), with ``half_extents`` (m)."""

    center: Vec3
    rpy: Vec3 = (0.0, 0.0, 0.0)
    half_extents: tuple[PositiveFloat, PositiveFloat, PositiveFloat]


class Link(_Model):
    name: Name
    capsules: list[Capsule] = []
    boxes: list[Box] = []
    mass: NonNegFloat = 0.0


class Mimic(_Model):
    """A coupled joint: ``q = multiplier * q[joint] + offset``, clipped to the joint's limits."""

    joint: Name
    multiplier: float = 1.0
    offset: float = 0.0


class Joint(_Model):
    """A joint moving ``child`` relative to ``parent``; ``origin`` is its frame at q = 0."""

    name: Name
    type: Literal["revolute", "prismatic"] = "revolute"
    parent: Name
    child: Name
    origin: Origin = Origin()
    axis: Vec3
    limits: tuple[float, float]
    open: float = Field(description="the joint's value when the hand is open (one of the limits)")
    mimic: Mimic | None = None


class Actuator(_Model):
    """One device motor driving one joint, linear in device units.

    ``range`` is the device's command range; ``open_value`` (one end of it) maps onto the
    joint's open limit and the other end onto the other limit.
    """

    name: Name
    joint: Name
    range: tuple[float, float] = (0.0, 1000.0)
    open_value: float = 1000.0
    max_speed: PositiveFloat = Field(description="joint units (rad or m) per second")
    max_force: PositiveFloat = Field(description="N at the finger's contact")


class Contact(_Model):
    """A finger's contact at one wrap level: a point inside the finger (link frame, m), and the
    pad thickness (m) from that point to the finger's surface."""

    link: Name
    point: Vec3
    pad: PositiveFloat


class Finger(_Model):
    name: Name
    links: list[Name] = Field(min_length=1)
    contacts: list[Contact] = Field(min_length=1, description="one per wrap level, 0 = fingertip")


class GraspTypeSpec(_Model):
    """One declared grasp type.

    ``fingers`` lists the thumb first (the finger on the grasp frame's -y side) and then the
    opposing fingers (+y side). The type's pre-shapes interpolate every actuated joint of its
    fingers (except the thumb-rotation joint, fixed at ``thumb_rotation``) between ``closed``
    and ``open`` (defaults: the joints' closed and open limits); fingers outside the set stay
    at their closed limit, curled out of the way.
    """

    name: Name
    fingers: list[Name] = Field(min_length=2)
    wrap: int = Field(ge=0, description="contact level on the fingers, 0 = fingertip")
    thumb_rotation: float | None = None
    approach_angle: float = Field(
        0.0, ge=-math.pi, le=math.pi, description="approach tilt from wrist +z toward +x (rad)"
    )
    open: dict[Name, float] = {}
    closed: dict[Name, float] = {}


class HandProfile(_Model):
    name: Name
    description: str = ""
    mass: PositiveFloat
    links: list[Link] = Field(min_length=1)
    joints: list[Joint] = []
    actuators: list[Actuator] = []
    fingers: list[Finger] = Field(min_length=2)
    thumb_rotation_joint: Name | None = None
    grasp_types: list[GraspTypeSpec] = Field(min_length=1)
    width_range: tuple[NonNegFloat, PositiveFloat]
    clearance: NonNegFloat = Field(0.01, description="pre-shape opening beyond the width (m)")
    closing_overlap: NonNegFloat = Field(
        0.02, description="how far below the width the closing posture aims (m)"
    )
    max_grip_force: PositiveFloat = Field(10.0, description="N per finger")
    symmetric: bool = Field(
        False, description="True when swapping the grasp's y sides gives the same hand pose"
    )


def _check_semantics(p: HandProfile) -> list[str]:
    """Cross-field checks pydantic cannot express; each message starts with its field path."""
    errs: list[str] = []

    def unique(items: list[Any], field: str) -> set[str]:
        seen: set[str] = set()
        for i, it in enumerate(items):
            if it.name in seen:
                errs.append(f"{field}.{i}.name: duplicate name {it.name!r}")
            seen.add(it.name)
        return seen

    links = unique(p.links, "links")
    joints = {j.name: j for j in p.joints}
    unique(p.joints, "joints")
    unique(p.actuators, "actuators")
    fingers = {f.name: f for f in p.fingers}
    unique(p.fingers, "fingers")
    unique(p.grasp_types, "grasp_types")

    children: dict[str, int] = {}
    for i, j in enumerate(p.joints):
        for fld in ("parent", "child"):
            if getattr(j, fld) not in links:
                errs.append(f"joints.{i}.{fld}: unknown link {getattr(j, fld)!r}")
        if j.child in children:
            errs.append(f"joints.{i}.child: link {j.child!r} already moved by another joint")
        children[j.child] = i
        lo, hi = j.limits
        if not lo < hi:
            errs.append(f"joints.{i}.limits: lower limit {lo} must be below upper limit {hi}")
        elif j.open not in (lo, hi):
            errs.append(f"joints.{i}.open: must equal one of the limits {list(j.limits)}")
        if math.hypot(*j.axis) < 1e-9:
            errs.append(f"joints.{i}.axis: must be non-zero")
        if j.mimic is not None:
            src = joints.get(j.mimic.joint)
            if src is None:
                errs.append(f"joints.{i}.mimic.joint: unknown joint {j.mimic.joint!r}")
            elif src.mimic is not None or src.name == j.name:
                errs.append(f"joints.{i}.mimic.joint: {src.name!r} must be an actuated joint")
    # A tree: following parents from any link must reach a root (a link no joint moves).
    parent_of = {j.child: j.parent for j in p.joints}
    for name in parent_of:
        seen_chain = {name}
        cur = name
        while cur in parent_of:
            cur = parent_of[cur]
            if cur in seen_chain:
                errs.append(f"joints: the joint chain through link {name!r} forms a cycle")
                break
            seen_chain.add(cur)

    actuated = {j.name for j in p.joints if j.mimic is None}
    driven: dict[str, int] = {}
    for i, a in enumerate(p.actuators):
        if a.joint not in joints:
            errs.append(f"actuators.{i}.joint: unknown joint {a.joint!r}")
        elif a.joint not in actuated:
            errs.append(f"actuators.{i}.joint: {a.joint!r} is a coupled (mimic) joint")
        elif a.joint in driven:
            errs.append(f"actuators.{i}.joint: {a.joint!r} already driven by another actuator")
        driven[a.joint] = i
        if not a.range[0] < a.range[1]:
            errs.append(f"actuators.{i}.range: lower end must be below upper end")
        elif a.open_value not in a.range:
            errs.append(f"actuators.{i}.open_value: must equal one end of the range")
    for name in sorted(actuated - set(driven)):
        errs.append(f"actuators: actuated joint {name!r} has no actuator")

    for i, f in enumerate(p.fingers):
        for k, ln in enumerate(f.links):
            if ln not in links:
                errs.append(f"fingers.{i}.links.{k}: unknown link {ln!r}")
        for k, c in enumerate(f.contacts):
            if c.link not in f.links:
                errs.append(f"fingers.{i}.contacts.{k}.link: {c.link!r} is not a link of {f.name}")

    if p.thumb_rotation_joint is not None and p.thumb_rotation_joint not in actuated:
        errs.append(f"thumb_rotation_joint: {p.thumb_rotation_joint!r} is not an actuated joint")
    for i, g in enumerate(p.grasp_types):
        if len(set(g.fingers)) != len(g.fingers):
            errs.append(f"grasp_types.{i}.fingers: a finger is listed twice")
        for k, fn in enumerate(g.fingers):
            f = fingers.get(fn)
            if f is None:
                errs.append(f"grasp_types.{i}.fingers.{k}: unknown finger {fn!r}")
            elif g.wrap >= len(f.contacts):
                errs.append(
                    f"grasp_types.{i}.wrap: finger {fn!r} has contacts for wrap levels "
                    f"0..{len(f.contacts) - 1} only"
                )
        if g.thumb_rotation is not None:
            tj = joints.get(p.thumb_rotation_joint or "")
            if tj is None:
                errs.append(
                    f"grasp_types.{i}.thumb_rotation: the profile has no thumb_rotation_joint"
                )
            elif not tj.limits[0] <= g.thumb_rotation <= tj.limits[1]:
                errs.append(f"grasp_types.{i}.thumb_rotation: outside {list(tj.limits)}")
        for fld in ("open", "closed"):
            for jn, v in getattr(g, fld).items():
                j = joints.get(jn)
                if j is None or jn not in actuated:
                    errs.append(f"grasp_types.{i}.{fld}.{jn}: not an actuated joint")
                elif not j.limits[0] <= v <= j.limits[1]:
                    errs.append(f"grasp_types.{i}.{fld}.{jn}: {v} outside {list(j.limits)}")
    lo, hi = p.width_range
    if not lo < hi:
        errs.append(f"width_range: minimum {lo} must be below maximum {hi}")
    return errs


def _format_validation(e: ValidationError) -> str:
    return "; ".join(
        f"{'.'.join(str(x) for x in err['loc']) or '<root>'}: {err['msg']}" for err in e.errors()
    )


def validate_profile(data: dict[str, Any]) -> HandProfile:
    """Validate a profile mapping (parsed YAML or an inline request body).

    Raises:
        ProfileError: detail lists each problem as ``field.path: message``.
    """
    if not isinstance(data, dict):
        raise ProfileError(f"<root>: a hand profile must be a mapping, got {type(data).__name__}")
    try:
        prof = HandProfile.model_validate(data)
    except ValidationError as e:
        raise ProfileError(_format_validation(e)) from None
    errs = _check_semantics(prof)
    if errs:
        raise ProfileError("; ".join(errs))
    return prof


def shipped_profiles() -> list[str]:
    """Names of the profiles shipped in ``hands/`` (sorted)."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.yaml"))


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ProfileError(f"<root>: {path.name} is not valid YAML: {e}") from None
    return data


def load_profile(spec: str | Path | dict[str, Any] | HandProfile) -> HandProfile:
    """Load a hand profile.

    Args:
        spec: a shipped profile name (``"inspire"``), a path to a YAML file, a mapping (an
            inline profile from a request), or an already validated ``HandProfile``.

    Raises:
        UnknownHandError: ``spec`` names no shipped profile and no existing file.
        ProfileError: the profile is invalid; the detail names the field path.
    """
    if isinstance(spec, HandProfile):
        return spec
    if isinstance(spec, dict):
        return validate_profile(spec)
    if isinstance(spec, str) and spec in shipped_profiles():
        return validate_profile(_read_yaml(PROFILE_DIR / f"{spec}.yaml"))
    path = Path(spec)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        return validate_profile(_read_yaml(path))
    raise UnknownHandError(
        f"unknown hand {str(spec)!r}; available: {', '.join(shipped_profiles())}"
    )
