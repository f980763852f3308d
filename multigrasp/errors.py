"""The exception tree every layer raises for bad input.

Each error carries a stable machine-readable ``code`` so the service can map it to an
``application/problem+json`` body (docs/design.md §9) and the CLI to a one-line message.
"""

from __future__ import annotations


class MultigraspError(Exception):
    """Base of every error multigrasp raises on purpose."""

    code = "multigrasp_error"
    status = 400

    def __init__(self, detail: str):
        super().__init__(detail)
        self.detail = detail


class InvalidCloudError(MultigraspError):
    """The point cloud is empty, has the wrong shape, non-finite values, or no usable points."""

    code = "invalid_cloud"
    status = 422


class CloudUnitsError(InvalidCloudError):
    """The cloud is surely not in metres (centimetres, millimetres): see planning.units."""

    code = "cloud_units"


class EmptyWorkspaceError(InvalidCloudError):
    """Every point of the cloud lies outside the requested workspace."""

    code = "empty_workspace"


class InvalidParameterError(MultigraspError):
    """A request option is out of range or inconsistent (camera pose, workspace, top_k, ...)."""

    code = "invalid_parameter"
    status = 422


class UnknownHandError(MultigraspError):
    """No hand profile of that name is installed."""

    code = "unknown_hand"
    status = 404


class ProfileError(MultigraspError):
    """A hand profile failed validation; ``detail`` names the offending field path."""

    code = "invalid_profile"
    status = 422


class UnknownGraspTypeError(MultigraspError):
    """A requested grasp type is not in the hand's taxonomy."""

    code = "unknown_grasp_type"
    status = 422


class CheckpointError(MultigraspError):
    """A model checkpoint is missing, corrupt, or made for another hand or A/D/C."""

    code = "checkpoint_error"
    status = 500
