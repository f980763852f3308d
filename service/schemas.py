"""Pydantic models of the HTTP API (DESIGN §9): the single source of its schema.

Requests are strict: unknown fields, NaN and ±Inf are refused with a 422 that names the field
path. Responses mirror :func:`multigrasp.planning.response.plan_response` field for field; the
service returns that dict as is and these models only document it (a test keeps them equal).
Units: metres, radians; poses are ``{position, rotation (3×3, columns = frame axes),
quaternion [x, y, z, w]}`` in the cloud (camera) frame.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from multigrasp.planning.planner import ANTIPODAL_SCALE, CENTROID_SCALE, MIN_ANTIPODAL, MIN_SCORE

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Vec4 = Annotated[list[float], Field(min_length=4, max_length=4)]
Row4 = Annotated[list[float], Field(min_length=4, max_length=4)]
Matrix3 = Annotated[list[Vec3], Field(min_length=3, max_length=3)]
Matrix4 = Annotated[list[Row4], Field(min_length=4, max_length=4)]
Point = tuple[float, float, float]
TrialId = Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.:-]+$")]

_EXAMPLE_CLOUD = [[0.01, -0.02, 0.61], [0.012, -0.02, 0.612], [0.014, -0.018, 0.611]]


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


# ----------------------------------------------------------------------------------- planning
class CloudIn(_Request):
    """One point cloud, camera frame, metres: ``points`` or ``points_b64``, not both."""

    points: list[Point] | None = Field(None, description="N×3 coordinates (m)")
    points_b64: str | None = Field(
        None, description="base64 of N×3 little-endian float32 (12·N bytes), row-major"
    )
    colors: list[Point] | None = Field(None, description="N×3 RGB in [0, 1] (unused for now)")
    colors_b64: str | None = Field(None, description="base64 of N×3 little-endian float32")

    @model_validator(mode="after")
    def _one_form(self) -> CloudIn:
        if (self.points is None) == (self.points_b64 is None):
            raise ValueError("give exactly one of cloud.points and cloud.points_b64")
        if self.colors is not None and self.colors_b64 is not None:
            raise ValueError("give at most one of cloud.colors and cloud.colors_b64")
        return self


class WorkspaceIn(_Request):
    """An axis-aligned box (m): world frame when ``camera_pose`` is given, else cloud frame."""

    min: Vec3
    max: Vec3


class PlanOptionsIn(_Request):
    """The planner options of DESIGN §9 (the fields of ``PlanOptions``)."""

    hand: str | dict[str, Any] = Field(
        "inspire", description="a shipped profile name (GET /v1/hands) or an inline profile"
    )
    top_k: int = Field(10, ge=1, le=100, description="grasps returned")
    max_candidates: int = Field(500, ge=1, le=5000, description="cells kept before collision")
    collision_check: bool = True
    grasp_types: list[str | int] | None = Field(
        None, min_length=1, description="allowed grasp types (names or indices); default all"
    )
    mode: Literal["exploit", "explore"] = Field(
        "exploit", description="explore = the paper's data-collection policy"
    )
    augment: int = Field(0, ge=0, le=10, description="random rigid copies of the cloud")
    include_geometry: bool = Field(False, description="return posed collision primitives")
    seed: int | None = Field(None, ge=0, le=2**63 - 1, description="random seed")
    camera_pose: Matrix4 | None = Field(
        None, description="4×4 rigid camera→world transform (row-major)"
    )
    workspace: WorkspaceIn | None = None
    num_seeds: int = Field(1024, ge=16, le=4096, description="grasp points sampled")
    approach_distance: float = Field(0.10, ge=0.0, le=0.3, description="pre-grasp stand-off (m)")
    min_antipodal: float = Field(
        MIN_ANTIPODAL, ge=0.0, le=1.0, description="exploit: lowest antipodal score ranked"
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

    def planner_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``Planner.plan`` (every option, workspace as a dict)."""
        return self.model_dump(exclude={"cloud"})


class PlanRequest(PlanOptionsIn):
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

    cloud: bytes = Field(
        json_schema_extra={"format": "binary"},
        description="the cloud file: .npy (N×3 or N×6, no pickles), .ply or .pcd",
    )
    params: str | None = Field(
        None, description="JSON object of the same options as the JSON body (no cloud)"
    )


class Pose(BaseModel):
    """A rigid pose in the cloud frame."""

    position: Vec3 = Field(description="m")
    rotation: Matrix3 = Field(description="3×3, columns are the frame's axes")
    quaternion: Vec4 = Field(description="[x, y, z, w]")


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
    width: float = Field(description="opening between the contacts (m)")
    depth: float = Field(description="fingertip depth past the grasp point (m)")
    grasp_pose: Pose = Field(description="x = approach, y = closing (GraspNet convention)")
    hand_pose: Pose = Field(description="the wrist (arm flange) at the grasp")
    pregrasp_hand_pose: Pose = Field(description="the wrist before the approach")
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


class PlanResponse(BaseModel):
    """The body of ``POST /v1/grasps``, identical to ``multigrasp plan --json``."""

    request_id: str
    hand: str
    grasps: list[GraspOut]
    timing_ms: dict[str, float] = Field(description="per planner stage and total (ms)")
    models: ModelsOut


# ------------------------------------------------------------------------------------- trials
class TrialIn(_Request):
    """One executed grasp and its outcome (DESIGN §12); the indices come from the grasp."""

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
    hand: str = Field(description="the `hand` of the plan response")
    representation: list[list[list[float]]] = Field(description="A×D×2, from the grasp")
    angle_index: int = Field(ge=0)
    depth_index: int = Field(ge=0)
    grasp_type_index: int = Field(ge=0)
    success: bool
    source: Literal["sim", "real"] = "real"
    request_id: str | None = Field(None, max_length=128, description="the plan's request_id")
    metadata: dict[str, Any] = Field(default_factory=dict, description="free JSON metadata")


class TrialOut(BaseModel):
    trial_id: str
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
