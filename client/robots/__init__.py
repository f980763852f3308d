"""multigrasp.client.robots: the robot side of a cell (docs/design.md §10).

One small class per device over its real SDK or protocol — ``UR5Arm`` (ur_rtde), ``FlexivArm``
(flexivrdk 2.x), ``InspireHand`` (RS-485 serial or Modbus TCP), ``RealSenseCamera``
(pyrealsense2) — the cell file (``load_cell``, ``connect_cell``), calibration and the pick
cycle (``GraspExecutor``). Every SDK is imported only when its device is opened, so importing
this package needs numpy, scipy, pydantic and PyYAML alone; every error is a ``RobotError``.
"""

from __future__ import annotations

import importlib
from typing import Any

from .base import Arm, Camera, Frame, Hand, Workspace
from .errors import (
    ConnectionError,
    DependencyError,
    MotionTimeoutError,
    ProtocolError,
    RobotError,
    SafetyStopError,
    UnreachableError,
    WorkspaceError,
)

_LAZY = {
    "UR5Arm": ".ur5",
    "FlexivArm": ".flexiv",
    "InspireHand": ".inspire",
    "RealSenseCamera": ".realsense",
    "ArmKinematics": ".kinematics",
    "CellConfig": ".cell",
    "Cell": ".cell",
    "load_cell": ".cell",
    "connect_cell": ".cell",
    "GraspExecutor": ".executor",
    "PickResult": ".executor",
    "hand_eye": ".calibration",
    "detect_board": ".calibration",
}

__all__ = [
    "Arm",
    "Camera",
    "ConnectionError",
    "DependencyError",
    "Frame",
    "Hand",
    "MotionTimeoutError",
    "ProtocolError",
    "RobotError",
    "SafetyStopError",
    "UnreachableError",
    "Workspace",
    "WorkspaceError",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
