"""The plan options, declared once (docs/pipeline.md, "Options").

:class:`PlanOptions` is the one declaration of every option a plan takes: its type, default,
range and help text. The HTTP request schema (``service.schemas.PlanOptionsIn``, derived with
:func:`request_fields`) and the ``multigrasp plan`` flags (``multigrasp.cli_options``) are built
from it, so a default or a range is written here and nowhere else. Fields in
:data:`LIBRARY_ONLY` are experiment knobs a user would not set: the library takes them, the
request and the CLI do not. Fields in :data:`DEPRECATED` are still accepted for one release and
ignored; the response says so.

Units: metres, radians.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from multigrasp.errors import InvalidParameterError

#: Exploit ranks only cells whose antipodal score reaches this (``ranking.AntipodalFloor``).
MIN_ANTIPODAL = 0.3
#: Lever-arm weight scale (m) of ``ranking.LeverArmWeight``; 0 turns it off.
CENTROID_SCALE = 0.06
#: Antipodal weight scale of ``ranking.AntipodalWeight``; 0 turns it off.
ANTIPODAL_SCALE = 0.6
#: The confidence cut under a decision model (``ranking.ConfidenceCut``).
MIN_SCORE = 0.5

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Row4 = Annotated[list[float], Field(min_length=4, max_length=4)]
Matrix4 = Annotated[list[Row4], Field(min_length=4, max_length=4)]
Mode = Literal["exploit", "explore"]
Frame = Literal["camera", "world"]


class WorkspaceIn(BaseModel):
    """An axis-aligned box (m): world frame when ``camera_pose`` is given, else cloud frame."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, title="WorkspaceIn")

    min: Vec3
    max: Vec3


class PlanOptions(BaseModel):
    """Every option of one plan; the defaults are the shipped behaviour (docs/design.md §9).

    Strict: a request's ``"true"`` is not a bool and ``"10"`` is not an int. The library
    validates the same declaration leniently (numpy scalars pass) through :meth:`parse`.
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)

    hand: str | dict[str, Any] = Field(
        "inspire", description="a shipped profile name (GET /v1/hands) or an inline profile"
    )
    top_k: int = Field(10, ge=1, le=100, description="grasps returned")
    max_candidates: int = Field(
        500, ge=1, le=5000, description="cells kept before the collision check"
    )
    collision_check: bool = Field(
        True, description="check the posed hand and its approach against the scene"
    )
    grasp_types: list[str | int] | None = Field(
        None, min_length=1, description="allowed grasp types (names or indices); default all"
    )
    mode: Mode = Field(
        "exploit", description="exploit ranks; explore = the paper's data-collection policy"
    )
    augment: int = Field(0, ge=0, le=10, description="random rigid copies of the cloud")
    include_geometry: bool = Field(False, description="return posed collision primitives")
    seed: int | None = Field(None, ge=0, le=2**63 - 1, description="random seed")
    camera_pose: Matrix4 | None = Field(
        None, description="4×4 rigid camera→world transform (row-major)"
    )
    workspace: WorkspaceIn | None = Field(
        None, description="box {min, max} (m) the scene is cropped to; world frame with a pose"
    )
    frame: Frame = Field(
        "camera",
        description="frame of every returned pose: camera (the cloud's) or world (needs "
        "camera_pose)",
    )
    num_seeds: int = Field(1024, ge=16, le=4096, description="grasp points sampled")
    approach_distance: float = Field(0.10, ge=0.0, le=0.3, description="pre-grasp stand-off (m)")
    min_antipodal: float = Field(
        MIN_ANTIPODAL,
        ge=0.0,
        le=1.0,
        description="exploit: lowest antipodal score ranked, and the contact check's floor; "
        "0 turns both off",
    )
    centroid_scale: float = Field(
        CENTROID_SCALE,
        ge=0.0,
        le=1.0,
        description="exploit: lever-arm weight scale (m), 1/(1+(d/scale)^2); 0 turns it off",
    )
    antipodal_scale: float = Field(
        ANTIPODAL_SCALE,
        ge=0.0,
        le=1.0,
        description="exploit with a decision model: antipodal weight min(1, s/scale); 0: off",
    )
    min_score: float | None = Field(
        None,
        ge=0.0,
        le=1.0,
        description=(
            f"exploit: lowest ranking score returned, so no grasp may come back; default "
            f"{MIN_SCORE} with a decision model (below it the model predicts a failure), 0 "
            "with the antipodal prior"
        ),
    )
    thumb_side: bool = Field(
        True, description="exploit: turn a grasp so the object's centroid is on the thumb's side"
    )
    unseen_check: bool = Field(
        True, description="exploit: refuse fingers that reach into space the camera never saw"
    )
    contact_check: bool = Field(
        True, description="exploit: re-measure the contacts on the raw points (min_antipodal)"
    )
    second_pass: bool = Field(
        True, description="exploit: top up from the seeds' next cells when fewer than top_k pass"
    )
    fallback: int = Field(
        0,
        ge=0,
        le=100,
        description="exploit: also return up to this many collision-free grasps from below the "
        "confidence cut, in their own list fallback_grasps (never in grasps; each marked "
        "below_cut): what a cell may try when nothing passes the cut; 0: none",
    )
    # --- library only (LIBRARY_ONLY): experiment knobs ---
    max_approach_angle: float = Field(
        float(np.pi / 3), gt=0.0, le=float(np.pi), description="approach cone half-angle (rad)"
    )
    candidates_per_seed: int = Field(1, ge=1, le=960, description="first-pass cells per seed")
    explore_types: Literal["uniform", "uncertain"] = Field(
        "uniform",
        description="explore's type per seed: uniform (the paper's draw) or uncertain (drawn "
        "by the decision model's p(1-p): active data collection)",
    )

    @model_validator(mode="after")
    def _world_needs_pose(self) -> PlanOptions:
        if self.frame == "world" and self.camera_pose is None:
            raise ValueError("frame 'world' needs camera_pose (the camera→world transform)")
        return self

    @classmethod
    def parse(cls, **kwargs: Any) -> tuple[PlanOptions, list[str]]:
        """(options, notes) from library keyword arguments: arrays, a ``Workspace`` and
        numpy scalars are accepted; deprecated fields are dropped with a note; any invalid
        value raises :class:`InvalidParameterError` naming the option."""
        notes = [f"option {k!r} is deprecated and ignored: {DEPRECATED[k]}" for k in kwargs
                 if k in DEPRECATED]  # fmt: skip
        obj = {k: _plain(k, v) for k, v in kwargs.items() if k not in DEPRECATED}
        try:
            return cls.model_validate(obj, strict=False), notes
        except ValidationError as exc:
            raise InvalidParameterError(_message(exc)) from None


#: Options the library takes but the request and the CLI do not (experiments).
LIBRARY_ONLY = frozenset({"max_approach_angle", "candidates_per_seed", "explore_types"})
#: Request fields that went: name -> note. Accepted and ignored for one release.
DEPRECATED: dict[str, str] = {}


def request_fields() -> dict[str, Any]:
    """``{name: (annotation, FieldInfo)}`` of the options a request may set, for
    ``pydantic.create_model`` (deprecated ones typed ``Any``, marked deprecated)."""
    out: dict[str, Any] = {
        name: (f.annotation, f)
        for name, f in PlanOptions.model_fields.items()
        if name not in LIBRARY_ONLY
    }
    for name, note in DEPRECATED.items():
        out[name] = (Any, Field(None, deprecated=note, description=f"ignored: {note}"))
    return out


def _plain(name: str, value: Any) -> Any:
    """A library value in the declaration's terms (arrays to lists, a Workspace to a box)."""
    if name == "workspace" and value is not None and hasattr(value, "lower"):
        return {"min": list(map(float, value.lower)), "max": list(map(float, value.upper))}
    if name == "workspace" and isinstance(value, dict):
        return {k: _plain("", v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _message(exc: ValidationError) -> str:
    """One line per error, each naming the option: ``top_k: Input should be ...``."""
    parts = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "options"
        msg = err["msg"].removeprefix("Value error, ")
        parts.append(
            f"{loc}: {msg}" if err["type"] != "extra_forbidden" else f"{loc}: unknown option"
        )
    return "; ".join(parts)
