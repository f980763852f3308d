"""Typed results of the SDK: ``Grasp`` (one, pydantic) and ``GraspSet`` (many, array-backed).

Conventions (docs/design.md §4): metres, radians; grasp frame x = approach, y = closing, z = x × y;
rotations are 3×3 with the frame axes as columns, in the cloud (camera) frame.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

#: GraspNet's GraspGroup ``height`` (m), the jaw thickness a 17-column row carries.
GRASPNET_HEIGHT = 0.02


class Pose(BaseModel):
    """A rigid pose: position (3,) m, rotation (3,3) (columns = the frame's axes),
    quaternion [x, y, z, w]; ``frame`` "camera" (the cloud's) or "world" (through the
    request's camera_pose); None from servers that predate it (then: camera)."""

    model_config = ConfigDict(extra="allow")

    frame: str | None = None
    position: list[float]
    rotation: list[list[float]]
    quaternion: list[float]

    def matrix(self) -> np.ndarray:
        """(4,4) float64 homogeneous transform."""
        T = np.eye(4)
        T[:3, :3] = np.asarray(self.rotation, np.float64)
        T[:3, 3] = np.asarray(self.position, np.float64)
        return T


class Posture(BaseModel):
    """Joint angles (rad) by joint name and device units by actuator name."""

    model_config = ConfigDict(extra="allow")

    joints: dict[str, float]
    actuators: dict[str, float]


class Postures(BaseModel):
    model_config = ConfigDict(extra="allow")

    preshape: Posture
    grasp: Posture


class Grasp(BaseModel):
    """One planned grasp, as the service returns it, plus the plan's ``hand`` and
    ``request_id`` so that :meth:`GraspClient.record_trial` needs nothing else."""

    model_config = ConfigDict(extra="allow")

    rank: int
    score: float
    antipodal_score: float
    grasp_type: str
    grasp_type_index: int
    angle_index: int
    depth_index: int
    width: float = Field(description="contact width (m): between the two contacts along y")
    opening_width: float | None = Field(
        None,
        description="opening width (m): the symmetric opening the hand needs (None from "
        "older servers)",
    )
    depth: float = Field(description="m")
    grasp_pose: Pose
    hand_pose: Pose = Field(description="the wrist/flange frame of the hand profile")
    pregrasp_hand_pose: Pose
    posture: Postures
    collision_free: bool
    representation: list[list[list[float]]] = Field(description="A×D×2")
    geometry: list[dict[str, Any]] | None = None
    hand: str = ""
    request_id: str | None = None


class GraspSet:
    """An array-backed set of K grasps (graspnetAPI's GraspGroup in spirit).

    Arrays: score, antipodal_score, width (contact), opening_width (NaN from older servers),
    depth (K,) float64; grasp_type_index, angle_index, depth_index (K,) int64; rotation (K,3,3);
    translation (K,3) m; hand_pose, pregrasp (K,4,4), in ``frame``; representation (K,A,D,2)
    float32. ``diagnostics``: the response's ``[{code, message, count?}]`` (why it is empty).
    ``fallback``: the response's ``fallback_grasps`` (below the confidence cut, asked for with
    ``fallback=N``) as a GraspSet, or None. ``look_again``: (3,) m in ``frame``, where a second
    view should look (an empty answer where the image border cuts an object), or None.
    ``grasps[i]`` / iteration give typed :class:`Grasp`.
    """

    def __init__(
        self,
        grasps: Sequence[Grasp],
        hand: str = "",
        request_id: str | None = None,
        timing_ms: dict[str, float] | None = None,
        models: dict[str, Any] | None = None,
        frame: str = "camera",
        diagnostics: Sequence[dict[str, Any]] | None = None,
    ):
        self._grasps = list(grasps)
        self.hand = hand
        self.request_id = request_id
        self.timing_ms = dict(timing_ms or {})
        self.models = dict(models or {})
        self.frame = frame
        self.diagnostics = [dict(d) for d in diagnostics or ()]
        self.fallback: GraspSet | None = None
        self.look_again: np.ndarray | None = None
        g = self._grasps
        self.score = np.array([x.score for x in g], np.float64)
        self.antipodal_score = np.array([x.antipodal_score for x in g], np.float64)
        self.width = np.array([x.width for x in g], np.float64)
        self.opening_width = np.array(
            [np.nan if x.opening_width is None else x.opening_width for x in g], np.float64
        )
        self.depth = np.array([x.depth for x in g], np.float64)
        self.grasp_type_index = np.array([x.grasp_type_index for x in g], np.int64)
        self.angle_index = np.array([x.angle_index for x in g], np.int64)
        self.depth_index = np.array([x.depth_index for x in g], np.int64)
        self.grasp_type = np.array([x.grasp_type for x in g], dtype=object)
        self.rotation = np.array([x.grasp_pose.rotation for x in g], np.float64).reshape(-1, 3, 3)
        self.translation = np.array([x.grasp_pose.position for x in g], np.float64).reshape(-1, 3)
        self.hand_pose = np.array([x.hand_pose.matrix() for x in g]).reshape(-1, 4, 4)
        self.pregrasp = np.array([x.pregrasp_hand_pose.matrix() for x in g]).reshape(-1, 4, 4)
        self.representation = np.array([x.representation for x in g], np.float32)

    @classmethod
    def from_response(cls, body: dict[str, Any]) -> GraspSet:
        """From a ``POST /v1/grasps`` body."""
        hand, rid = body.get("hand", ""), body.get("request_id")
        grasps = [
            Grasp.model_validate({**g, "hand": hand, "request_id": rid}) for g in body["grasps"]
        ]
        out = cls(grasps, hand, rid, body.get("timing_ms"), body.get("models"),
                  body.get("frame") or "camera", body.get("diagnostics"))  # fmt: skip
        below = [
            Grasp.model_validate(
                {**{k: v for k, v in g.items() if k != "below_cut"}, "hand": hand,
                 "request_id": rid}
            )
            for g in body.get("fallback_grasps") or ()
        ]  # fmt: skip
        out.fallback = (
            cls(below, hand, rid, out.timing_ms, out.models, out.frame) if below else None
        )
        look = body.get("look_again")
        if look:
            out.look_again = np.asarray(look["position"], np.float64)
        return out

    def __len__(self) -> int:
        return len(self._grasps)

    def __iter__(self) -> Iterator[Grasp]:
        return iter(self._grasps)

    def __getitem__(self, index):
        """An int gives one Grasp; a slice, int array or bool mask gives a GraspSet."""
        if isinstance(index, int | np.integer):
            return self._grasps[int(index)]
        return self.take(np.arange(len(self))[index])

    def __repr__(self) -> str:
        return f"GraspSet({len(self)} grasps, hand={self.hand!r})"

    def take(self, index: Sequence[int] | np.ndarray) -> GraspSet:
        """A GraspSet of the grasps at ``index`` (ints, in that order)."""
        idx = np.asarray(index, np.int64).reshape(-1)
        return GraspSet(
            [self._grasps[i] for i in idx], self.hand, self.request_id, self.timing_ms,
            self.models, self.frame, self.diagnostics,
        )  # fmt: skip

    def sorted(self, by: str = "score", descending: bool = True) -> GraspSet:
        """Sorted by an array attribute (``score``, ``width``, ``antipodal_score``, ...)."""
        key = np.asarray(getattr(self, by))
        order = np.argsort(-key if descending else key, kind="stable")
        return self.take(order)

    def filter(
        self,
        grasp_types: str | int | Sequence[str | int] | None = None,
        min_score: float | None = None,
    ) -> GraspSet:
        """The grasps of the given types (names or indices) and/or with score >= min_score."""
        keep = np.ones(len(self), bool)
        if grasp_types is not None:
            wanted = [grasp_types] if isinstance(grasp_types, str | int) else list(grasp_types)
            names = {t for t in wanted if isinstance(t, str)}
            idx = {int(t) for t in wanted if not isinstance(t, str)}
            keep &= np.array(
                [g.grasp_type in names or g.grasp_type_index in idx for g in self._grasps], bool
            )
        if min_score is not None:
            keep &= self.score >= min_score
        return self.take(np.flatnonzero(keep))

    def filter_type(self, *grasp_types: str | int) -> GraspSet:
        """Shorthand for ``filter(grasp_types=...)``."""
        return self.filter(grasp_types=list(grasp_types))

    def to_graspnet_array(self, height: float = GRASPNET_HEIGHT, object_id: int = -1) -> np.ndarray:
        """(K,17) float64 GraspNet GraspGroup rows:
        [score, width, height, depth, R (9, row-major), t (3), object_id]; width is the
        opening width (GraspNet's gripper width), the contact width from older servers."""
        K = len(self)
        out = np.empty((K, 17), np.float64)
        out[:, 0] = self.score
        out[:, 1] = np.where(np.isfinite(self.opening_width), self.opening_width, self.width)
        out[:, 2] = height
        out[:, 3] = self.depth
        out[:, 4:13] = self.rotation.reshape(K, 9)
        out[:, 13:16] = self.translation
        out[:, 16] = object_id
        return out


class HandSummary(BaseModel):
    model_config = ConfigDict(extra="allow")

    name: str
    description: str = ""
    num_joints: int
    actuators: list[str]
    num_grasp_types: int
    width_range: list[float]
    ranking: str


class TrialReceipt(BaseModel):
    """What ``POST /v1/trials`` answers: the id, whether it was new, the hand's count."""

    model_config = ConfigDict(extra="allow")

    trial_id: str
    created: bool
    hand: str
    count: int


class TrackUpdate(BaseModel):
    """One frame of a track (``POST /v1/tracks/{id}``): the tracked grasp now (the prediction
    when ``lost``), the similarity of its representation in [0, 1], and ``motion``, the 4×4
    world-frame motion of the target since the previous frame."""

    model_config = ConfigDict(extra="allow")

    grasp: Grasp
    similarity: float
    lost: bool
    motion: list[list[float]]

    def motion_matrix(self) -> np.ndarray:
        """(4,4) float64 ``motion``."""
        return np.asarray(self.motion, np.float64)


__all__ = [
    "Grasp",
    "GraspSet",
    "HandSummary",
    "Pose",
    "Posture",
    "TrackUpdate",
    "TrialReceipt",
]
