"""Pydantic models of the HTTP API (docs/design.md §9): the single source of its schema.

Requests are strict: unknown fields, NaN and ±Inf, and values of the wrong JSON type (a string
for a boolean or a number) are refused with a 422 that names the field path; every constraint
the service checks on a single field is stated in the schema (lengths, ranges, base64 form,
N×3), so the OpenAPI document is exact. Responses mirror
:func:`multigrasp.planning.response.plan_response` field for field; the service returns that
dict as is and these models only document it (a test keeps them equal).
Units: metres, radians; poses are ``{position, rotation (3×3, columns = frame axes),
quaternion [x, y, z, w]}``, in the camera (cloud) frame unless the request asks for
``frame: "world"`` (every pose says its ``frame``). The plan options come from one
declaration, ``planning.options``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, WithJsonSchema, create_model, model_validator

from multigrasp.models.representation.base import DEPTHS, NUM_ANGLES
from multigrasp.planning.options import PlanOptions, WorkspaceIn, request_fields
from multigrasp.planning.preprocess import MIN_POINTS

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Vec4 = Annotated[list[float], Field(min_length=4, max_length=4)]
Row4 = Annotated[list[float], Field(min_length=4, max_length=4)]
Matrix3 = Annotated[list[Vec3], Field(min_length=3, max_length=3)]
Matrix4 = Annotated[list[Row4], Field(min_length=4, max_length=4)]
# Some constraints are stated in the schema (WithJsonSchema, json_schema_extra) but checked by
# the service itself, so a violation keeps its specific problem code (invalid_cloud,
# invalid_trial) instead of the generic validation_error; either way it is a 422.

#: Coordinates beyond a kilometre are no camera's cloud (a cloud in millimetres, mostly).
MAX_COORD_M = 1000.0


def _triple(lo: float, hi: float) -> dict[str, Any]:
    item = {"type": "number", "minimum": lo, "maximum": hi}
    return {"type": "array", "items": item, "minItems": 3, "maxItems": 3}


Point = Annotated[
    list[float],
    Field(min_length=3, max_length=3),
    WithJsonSchema(_triple(-MAX_COORD_M, MAX_COORD_M)),
]
Colour = Annotated[list[float], Field(min_length=3, max_length=3), WithJsonSchema(_triple(0, 1))]
#: The default ``MAX_POINTS`` (the schema states the service's own limit, ``build_openapi``).
DEFAULT_MAX_POINTS = 1_500_000
#: base64 of N×3 little-endian float32: 12 bytes per point are exactly 16 characters, so a valid
#: value is whole 16-character groups with no padding.
B64_POINTS_PATTERN = r"^(?:[A-Za-z0-9+/]{16})+$"
A, D = NUM_ANGLES, len(DEPTHS)
_CELL = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
_ROW = {"type": "array", "items": _CELL, "minItems": D, "maxItems": D}
#: A×D×2, checked by the service (invalid_trial) against its representation's A and D.
Representation = Annotated[
    list[list[list[float]]],
    WithJsonSchema({"type": "array", "items": _ROW, "minItems": A, "maxItems": A}),
]
TrialId = Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.:-]+$")]

_EXAMPLE_CLOUD = [[0.01, -0.02, 0.61], [0.012, -0.02, 0.612], [0.014, -0.018, 0.611]]


class _Request(BaseModel):
    # strict: JSON types as declared (no "yes" -> True, no "5" -> 5); ints still fill floats.
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


# ----------------------------------------------------------------------------------- planning
def _cloud_schema(schema: dict[str, Any]) -> None:
    """State in the schema what ``_one_form`` checks: one of the two point forms, at most one
    colour form, and no explicit nulls (an absent field is how a form is left out)."""
    for prop in schema["properties"].values():
        forms = [f for f in prop.pop("anyOf", []) if f.get("type") != "null"]
        if forms:
            prop.update(forms[0])
        prop.pop("default", None)
    schema["oneOf"] = [
        {"required": ["points"], "not": {"required": ["points_b64"]}},
        {"required": ["points_b64"], "not": {"required": ["points"]}},
    ]
    schema["not"] = {"required": ["colors", "colors_b64"]}


class CloudIn(_Request):
    """One point cloud, camera frame, metres: ``points`` or ``points_b64``, not both."""

    model_config = ConfigDict(json_schema_extra=_cloud_schema)

    points: list[Point] | None = Field(
        None,
        # At least MIN_POINTS (invalid_cloud); at most the service's MAX_POINTS (413; the
        # live value is stated by build_openapi).
        json_schema_extra={"minItems": MIN_POINTS, "maxItems": DEFAULT_MAX_POINTS},
        description=f"N×3 coordinates (m), N ≥ {MIN_POINTS}",
    )
    points_b64: str | None = Field(
        None,
        json_schema_extra={
            "minLength": 16 * MIN_POINTS,
            "maxLength": 16 * DEFAULT_MAX_POINTS,
            "pattern": B64_POINTS_PATTERN,
        },
        description="base64 of N×3 little-endian float32 (12·N bytes, 16·N characters), row-major",
    )
    colors: list[Colour] | None = Field(
        None,
        json_schema_extra={"maxItems": DEFAULT_MAX_POINTS},
        description="N×3 RGB in [0, 1], one per point",
    )
    colors_b64: str | None = Field(
        None,
        json_schema_extra={"maxLength": 16 * DEFAULT_MAX_POINTS, "pattern": B64_POINTS_PATTERN},
        description="base64 of N×3 little-endian float32 RGB in [0, 1], one per point",
    )

    @model_validator(mode="before")
    @classmethod
    def _no_nulls(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for key, value in data.items():
                if value is None and key in cls.model_fields:
                    raise ValueError(f"cloud.{key} must not be null; leave it out instead")
        return data

    @model_validator(mode="after")
    def _one_form(self) -> CloudIn:
        if (self.points is None) == (self.points_b64 is None):
            raise ValueError("give exactly one of cloud.points and cloud.points_b64")
        if self.colors is not None and self.colors_b64 is not None:
            raise ValueError("give at most one of cloud.colors and cloud.colors_b64")
        return self


def _plan_options_in() -> type[BaseModel]:
    """The request's options, derived from the one declaration
    (:class:`multigrasp.planning.options.PlanOptions`) without its library-only fields."""
    model = create_model(
        "PlanOptionsIn",
        __base__=_PlanOptionsBase,
        __doc__="The planner options of docs/design.md §9 (derived from ``planning.options``).",
        **request_fields(),
    )
    return model


class _PlanOptionsBase(_Request):
    """The base of the derived ``PlanOptionsIn``: strict like every request."""

    _world_needs_pose = model_validator(mode="after")(PlanOptions._world_needs_pose)

    def planner_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``Planner.plan`` (every option, workspace as a dict)."""
        return self.model_dump(exclude={"cloud"})


PlanOptionsIn = _plan_options_in()


class PlanRequest(PlanOptionsIn):  # type: ignore[misc, valid-type]
    """``POST /v1/grasps`` as JSON: the cloud plus the options."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "cloud": {"points": _EXAMPLE_CLOUD},
                    "hand": "inspire",
                    "top_k": 5,
                    "workspace": {"min": [-0.3, -0.3, 0.2], "max": [0.3, 0.3, 1.0]},
                },
                {"cloud": {"points_b64": "AAAAAAAAAAAAAAAA..."}, "top_k": 10, "mode": "explore"},
            ]
        }
    )

    cloud: CloudIn


class PlanMultipart(BaseModel):
    """``POST /v1/grasps`` as ``multipart/form-data``: a cloud file plus JSON options."""

    model_config = ConfigDict(extra="forbid")

    cloud: bytes = Field(
        json_schema_extra={"format": "binary"},
        description="the cloud file: .npy (N×3 or N×6, no pickles), .ply or .pcd",
    )
    # A JSON part (the request body's ``encoding`` says application/json); build_openapi
    # states its schema as the options object itself, so a client or a fuzzer knows what the
    # part must hold.
    params: dict[str, Any] | None = Field(
        None, description="the same options as the JSON body (no cloud), as a JSON part"
    )


class Pose(BaseModel):
    """A rigid pose in ``frame``: the camera (cloud) frame, or the world through camera_pose."""

    frame: Literal["camera", "world"] = Field(description="the frame the pose is in")
    position: Vec3 = Field(description="m")
    rotation: Matrix3 = Field(description="3×3, columns are the frame's axes")
    quaternion: Vec4 = Field(description="the same rotation as a unit quaternion [x, y, z, w]")


class Posture(BaseModel):
    """A hand posture: joint angles (rad, by joint) and device units (by actuator)."""

    joints: dict[str, float]
    actuators: dict[str, float]


class Postures(BaseModel):
    preshape: Posture
    grasp: Posture


class CapsuleOut(BaseModel):
    type: Literal["capsule"]
    a: Vec3
    b: Vec3
    radius: float


class BoxOut(BaseModel):
    type: Literal["box"]
    center: Vec3
    rotation: Matrix3
    half_extents: Vec3


class GraspOut(BaseModel):
    """One ranked grasp; ``representation`` and the three indices are what a trial needs."""

    rank: int = Field(description="1 = best")
    score: float = Field(description="ranking score in [0, 1]")
    antipodal_score: float = Field(description="the parallel grasp's antipodal score in [0, 1]")
    grasp_type: str
    grasp_type_index: int = Field(description="c, index into the hand's grasp types")
    angle_index: int = Field(description="a, in-plane angle θ = a·π/A")
    depth_index: int = Field(description="d, index into the depths")
    width: float = Field(
        description="contact width (m): the distance between the two contacts along the "
        "closing axis (grasp_pose's y)"
    )
    opening_width: float = Field(
        description="opening width (m): the symmetric opening, centred on the grasp point, "
        "that clears both contacts (2 × the larger contact offset + margin); what the "
        "pre-shape opens to"
    )
    depth: float = Field(description="fingertip depth past the grasp point (m)")
    grasp_pose: Pose = Field(
        description="the grasp frame at the grasp point: x = approach, y = closing "
        "(GraspNet convention)"
    )
    hand_pose: Pose = Field(
        description="the hand profile's wrist/flange frame at the grasp: origin at the arm "
        "flange face, +z toward the fingertips, +x the palm normal, +y the thumb's side"
    )
    pregrasp_hand_pose: Pose = Field(
        description="the same wrist/flange frame approach_distance back along the approach"
    )
    posture: Postures
    collision_free: bool
    representation: list[list[list[float]]] = Field(description="A×D×2 seed representation")
    geometry: list[CapsuleOut | BoxOut] | None = Field(
        None, description="posed collision primitives (include_geometry)"
    )


class ModelsOut(BaseModel):
    representation: str
    decision: str | None
    ranking: Literal["decision-model", "antipodal-prior", "explore"]


class Diagnostic(BaseModel):
    """One reason or hint, in plain words, with the count behind it when there is one."""

    code: str = Field(description="stable machine-readable code, e.g. confidence_cut")
    message: str
    count: int | float | None = Field(None, description="the number the message is about")


class FallbackGraspOut(GraspOut):
    """A grasp from below the confidence cut (request option ``fallback``)."""

    below_cut: Literal[True] = Field(description="always true: the ranking predicts a failure")


class LookAgainOut(BaseModel):
    """Where a second view should look, for an empty answer (docs/api.md, "Plan response")."""

    frame: Literal["camera", "world"]
    position: list[float] = Field(
        min_length=3, max_length=3,
        description="mean of the object points the image border cuts (m, in frame): move a "
        "wrist camera parallel to the table until its optical axis meets it, and plan again",
    )  # fmt: skip
    cut_points: int = Field(ge=1, description="object voxels (5 mm) on the image border")


class PlanResponse(BaseModel):
    """The body of ``POST /v1/grasps``, identical to ``multigrasp plan --json``."""

    request_id: str
    hand: str
    frame: Literal["camera", "world"] = Field(description="the frame of every returned pose")
    grasps: list[GraspOut]
    fallback_grasps: list[FallbackGraspOut] = Field(
        description="with the request option fallback: N, up to N collision-free grasps from "
        "below the confidence cut (never in grasps); empty otherwise"
    )
    look_again: LookAgainOut | None = Field(
        None,
        description="for an empty answer where the image border cuts an object: where a "
        "second view (a camera that can move) should look; null otherwise",
    )
    diagnostics: list[Diagnostic] = Field(
        description="why the answer is what it is; never empty when grasps is empty"
    )
    timing_ms: dict[str, float] = Field(description="per planner stage and total (ms)")
    models: ModelsOut


# ------------------------------------------------------------------------------------- trials
class TrialIn(_Request):
    """One executed grasp and its outcome (docs/design.md §12); the indices come from the grasp."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "trial_id": "cell3-2024-05-01-0001",
                    "hand": "inspire",
                    "representation": [[[0.8, 0.04]] * 5] * 12,
                    "angle_index": 3,
                    "depth_index": 1,
                    "grasp_type_index": 4,
                    "success": True,
                    "source": "real",
                    "metadata": {"object": "mug", "operator": "lab-a"},
                }
            ]
        }
    )

    trial_id: TrialId | None = Field(
        None, description="client-chosen id; a retried POST with the same id is stored once"
    )
    hand: str = Field(min_length=1, max_length=128, description="the `hand` of the plan response")
    representation: Representation = Field(description=f"A×D×2 = {A}×{D}×2, from the grasp")
    angle_index: int = Field(ge=0, json_schema_extra={"maximum": A - 1})
    depth_index: int = Field(ge=0, json_schema_extra={"maximum": D - 1})
    grasp_type_index: int = Field(ge=0, description="below the hand's number of grasp types")
    success: bool
    source: Literal["sim", "real"] = "real"
    request_id: str | None = Field(None, max_length=128, description="the plan's request_id")
    metadata: dict[str, Any] = Field(default_factory=dict, description="free JSON metadata")


class TrialOut(BaseModel):
    trial_id: TrialId
    created: bool = Field(description="false when the trial_id was already stored")
    hand: str
    count: int = Field(description="trials stored for this hand")


# -------------------------------------------------------------------------------- hands/models
class GraspTypeOut(BaseModel):
    index: int
    name: str
    fingers: list[str]
    wrap: int


class HandSummary(BaseModel):
    name: str
    description: str
    num_joints: int
    actuators: list[str]
    num_grasp_types: int
    width_range: list[float] = Field(description="[min, max] m")
    ranking: Literal["decision-model", "antipodal-prior"]


class HandDetail(HandSummary):
    joints: list[str]
    grasp_types: list[GraspTypeOut]
    profile: dict[str, Any] = Field(description="the full profile (can be sent inline)")


class RepresentationInfo(BaseModel):
    name: str
    num_angles: int = Field(description="A")
    depths: list[float] = Field(description="D depths (m)")


class DecisionInfo(BaseModel):
    hand: str
    name: str | None
    card: dict[str, Any] | None = Field(description="the model card, null without a model")


class ModelsInfo(BaseModel):
    representation: RepresentationInfo
    decision: list[DecisionInfo]


class Health(BaseModel):
    status: Literal["ok"]
    version: str


class Readiness(BaseModel):
    ready: bool
    hands: list[str]
    pool_size: int
    in_flight: int
    queue_depth: int
    queue_size: int


class TrialRecord(BaseModel):
    """``GET /v1/trials/{trial_id}``: one stored trial as it was posted, plus its id."""

    trial_id: TrialId
    hand: str
    representation: list[list[list[float]]] = Field(description="A×D×2")
    angle_index: int
    depth_index: int
    grasp_type_index: int
    success: bool
    source: str
    request_id: str | None
    metadata: dict[str, Any]


class Problem(BaseModel):
    """``application/problem+json`` (RFC 9457) body of every error."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "type": "urn:multigrasp:problem:invalid_cloud",
                    "title": "Unprocessable Content",
                    "status": 422,
                    "detail": "cloud has 1 points; at least 10 are needed",
                    "code": "invalid_cloud",
                }
            ]
        }
    )

    type: str
    title: str
    status: int
    detail: str
    code: str


# ------------------------------------------------------------------------------------- tracks
class TargetIn(_Request):
    """Where the tracked grasp should be: the plan's grasp nearest this point."""

    point: Vec3 = Field(description="m, in the request's frame (world with frame: world)")


class TrackCreate(_Request):
    """``POST /v1/tracks``: plan on the first frame and start tracking one grasp."""

    cloud: CloudIn
    hand: str | dict[str, Any] = Field(
        "inspire", description="a shipped profile name (GET /v1/hands) or an inline profile"
    )
    camera_pose: Matrix4 | None = Field(
        None, description="4×4 rigid camera→world transform (row-major) of this frame"
    )
    workspace: WorkspaceIn | None = None
    target: TargetIn | None = Field(None, description="default: the best grasp")
    frame: Literal["camera", "world"] = Field(
        "camera", description="frame of every returned pose (world needs camera_pose)"
    )


class TrackUpdateIn(_Request):
    """``POST /v1/tracks/{track_id}``: the next frame (with a moving camera, its pose)."""

    cloud: CloudIn
    camera_pose: Matrix4 | None = Field(
        None, description="4×4 camera→world of this frame; default: the last one given"
    )


class TrackCreated(BaseModel):
    track_id: str
    grasp: GraspOut


class TrackUpdateOut(BaseModel):
    grasp: GraspOut = Field(description="the tracked grasp now (the prediction when lost)")
    similarity: float = Field(ge=0.0, le=1.0, description="of the associated representation")
    lost: bool = Field(description="nothing similar near the predicted grasp")
    motion: Matrix4 = Field(description="4×4 world-frame motion of the target since last frame")
