"""The robot side's exception tree: every adapter raises a ``RobotError`` subclass whose message
says what to check (cable, IP, mode, e-stop), never a bare SDK exception.

RobotError
├── DependencyError     the device's SDK is not installed (or has no wheel for this Python)
├── ConnectionError     the device does not answer (cable, IP, port, power)
├── ProtocolError       it answered, but not in its protocol (bad checksum, wrong length)
├── WorkspaceError      a target lies outside the workspace box or too close to the table
├── UnreachableError    no inverse-kinematics solution within the joint limits
├── MotionTimeoutError  a motion or hand step did not finish in time
└── SafetyStopError     protective or emergency stop, fault, or the arm is not operational
"""

from __future__ import annotations

import builtins

__all__ = [
    "ConnectionError",
    "DependencyError",
    "MotionTimeoutError",
    "ProtocolError",
    "RobotError",
    "SafetyStopError",
    "UnreachableError",
    "WorkspaceError",
]


class RobotError(Exception):
    """Base of every error of ``multigrasp.client.robots``."""


class DependencyError(RobotError, ImportError):
    """A device SDK is missing; the message names the pip package (and the extra)."""


class ConnectionError(RobotError, builtins.ConnectionError):  # noqa: A001 - stdlib-like name
    """No answer from a device."""


class ProtocolError(RobotError):
    """A device's answer broke its protocol (checksum, framing, length)."""


class WorkspaceError(RobotError):
    """A commanded target (or the posed hand there) leaves the workspace; nothing was sent."""


class UnreachableError(RobotError):
    """The arm's inverse kinematics has no solution for a target within the joint limits."""


class MotionTimeoutError(RobotError, builtins.TimeoutError):
    """A motion did not finish within its timeout (the arm was stopped)."""


class SafetyStopError(RobotError):
    """The arm is in a protective or emergency stop, a fault, or not operational."""


def require(module: str, package: str, extra: str = "robots", hint: str = ""):
    """Import ``module`` or raise DependencyError naming ``package`` (lazy SDK imports)."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        msg = (
            f"{module} is not installed: pip install '{package}' "
            f"(or pip install 'multigrasp[{extra}]')"
        )
        raise DependencyError(msg + (f"; {hint}" if hint else "") + f" [{exc}]") from exc
