"""multigrasp.client: the thin SDK of the grasp service (httpx + numpy + pydantic only).

``GraspClient`` / ``AsyncGraspClient`` send clouds as base64 float32 and return a
``GraspSet``; ``record_trial`` posts an executed grasp's outcome back. Robot adapters live in
``multigrasp.client.robots`` (imported separately).
"""

try:
    import httpx  # noqa: F401 - the SDK's one transport; name the extra when it is missing
except ModuleNotFoundError as exc:
    raise ModuleNotFoundError(
        "multigrasp.client needs httpx: pip install 'multigrasp[client]'", name="httpx"
    ) from exc

from ._builder import RequestBuilder, RetryPolicy, encode_points
from ._client import AsyncGraspClient, AsyncTrack, GraspClient, Track
from .errors import ApiError, MultigraspClientError, TimeoutError, TransportError
from .types import Grasp, GraspSet, HandSummary, Pose, Posture, TrackUpdate, TrialReceipt

__all__ = [
    "ApiError",
    "AsyncGraspClient",
    "AsyncTrack",
    "Grasp",
    "GraspClient",
    "GraspSet",
    "HandSummary",
    "MultigraspClientError",
    "Pose",
    "Posture",
    "RequestBuilder",
    "RetryPolicy",
    "TimeoutError",
    "Track",
    "TrackUpdate",
    "TransportError",
    "TrialReceipt",
    "encode_points",
]
