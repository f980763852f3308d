"""The interfaces every arm, hand and camera of a cell implements, and their shared helpers.

Frames and units (docs/design.md §4, §10): metres, radians, seconds. An arm's poses are (4, 4)
float64
homogeneous transforms **base → TCP** in the controller's base frame, where the TCP is the hand's
wrist frame: the flange → hand mount transform of the cell file is set once on the controller as
its TCP (``setTcp`` on a UR, the active tool on a Flexiv, the twin's ``tcp`` in the simulator), so
no caller multiplies it in again. ``flange_pose()`` is base → flange (for calibration).

A camera's points are (N, 3) float32 metres in its depth optical frame (x right, y down, z
forward). A hand speaks device units: 0..1000 per actuator, 1000 = open, in the DOF order little,
ring, middle, index, thumb-bend, thumb-rotate (the Inspire register order).

The Protocols are what other code types against (the executor, a hand-over servo loop); the
``ArmBase`` ABC gives adapters the workspace check and the context manager.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import WorkspaceError

__all__ = [
    "Arm",
    "ArmBase",
    "Camera",
    "Frame",
    "Hand",
    "HAND_DOF",
    "STATUS_FORCE_STOP",
    "STATUS_REACHED",
    "Workspace",
    "from_quat_pose",
    "from_rotvec_pose",
    "to_quat_pose",
    "to_rotvec_pose",
]

#: actuators of an Inspire hand, register order
HAND_DOF = ("little", "ring", "middle", "index", "thumb_bend", "thumb_rotate")

# Inspire STATUS codes per finger (RH56 manual): 0 releasing, 1 grasping, 2 reached the target
# position, 3 stopped by the force limit, 5 current protection, 6 stalled, 7 actuator fault.
STATUS_RELEASING, STATUS_GRASPING = 0, 1
STATUS_REACHED, STATUS_FORCE_STOP = 2, 3
STATUS_CURRENT_STOP, STATUS_STALLED, STATUS_FAULT = 5, 6, 7
#: a finger in one of these states has stopped moving
STATUS_STOPPED = frozenset({STATUS_REACHED, STATUS_FORCE_STOP, STATUS_CURRENT_STOP, STATUS_STALLED})


# ------------------------------------------------------------------------------- poses
def to_rotvec_pose(T: np.ndarray) -> list[float]:
    """(4, 4) → ``[x, y, z, rx, ry, rz]`` (UR's pose: position m, rotation vector rad)."""
    T = np.asarray(T, np.float64)
    return [*map(float, T[:3, 3]), *map(float, Rotation.from_matrix(T[:3, :3]).as_rotvec())]


def from_rotvec_pose(p: Sequence[float]) -> np.ndarray:
    """``[x, y, z, rx, ry, rz]`` → (4, 4) float64."""
    p = np.asarray(p, np.float64).reshape(6)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(p[3:]).as_matrix()
    T[:3, 3] = p[:3]
    return T


def to_quat_pose(T: np.ndarray) -> list[float]:
    """(4, 4) → ``[x, y, z, qw, qx, qy, qz]`` (Flexiv's pose, scalar first)."""
    T = np.asarray(T, np.float64)
    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
    return [*map(float, T[:3, 3]), float(w), float(x), float(y), float(z)]


def from_quat_pose(p: Sequence[float]) -> np.ndarray:
    """``[x, y, z, qw, qx, qy, qz]`` → (4, 4) float64."""
    p = np.asarray(p, np.float64).reshape(7)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([p[4], p[5], p[6], p[3]]).as_matrix()
    T[:3, 3] = p[:3]
    return T


def _as_pose(T: Any, what: str = "pose") -> np.ndarray:
    T = np.asarray(T, np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise WorkspaceError(f"{what} must be a finite (4, 4) transform, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
        raise WorkspaceError(f"{what}: the rotation part is not a rotation matrix")
    return T


# ------------------------------------------------------------------------------- workspace
@dataclass(frozen=True)
class Workspace:
    """An axis-aligned box in the arm's base frame (m) plus a table plane.

    Attributes:
        lo, hi: (3,) box corners; every TCP target and every point of the posed hand must lie
            inside.
        table_z: height of the table top in the base frame (m); None: no table check.
        clearance: the posed hand must stay this far above ``table_z`` (m).
    """

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    table_z: float | None = None
    clearance: float = 0.0

    def __post_init__(self) -> None:
        if not np.all(np.asarray(self.hi) > np.asarray(self.lo)):
            raise ValueError(f"workspace: every max must exceed its min ({self.lo}, {self.hi})")

    @classmethod
    def of(cls, box: Any, **kw) -> Workspace:
        """From a ``Workspace``, a ``((x0, y0, z0), (x1, y1, z1))`` pair or a {min, max} dict."""
        if isinstance(box, Workspace):
            return box
        if isinstance(box, dict):
            box = (box["min"], box["max"])
        lo, hi = (tuple(float(v) for v in np.asarray(c, np.float64).reshape(3)) for c in box)
        return cls(lo, hi, **kw)

    def violations(self, points: np.ndarray, radii: np.ndarray | None = None) -> np.ndarray:
        """(N,) bool: points (N, 3) m (spheres of ``radii`` (N,) m) that leave the box or dip
        below ``table_z + clearance``."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        r = np.zeros(len(p)) if radii is None else np.broadcast_to(radii, (len(p),))
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        bad = np.any(p - r[:, None] < lo, axis=1) | np.any(p + r[:, None] > hi, axis=1)
        if self.table_z is not None:
            bad |= p[:, 2] - r < self.table_z + self.clearance
        return bad

    def check(self, T: np.ndarray, what: str = "target") -> np.ndarray:
        """Raise WorkspaceError unless the TCP of ``T`` (4, 4) lies in the box; returns T."""
        T = _as_pose(T, what)
        if not self._in_box(T[:3, 3]):
            raise WorkspaceError(
                f"{what} at {np.round(T[:3, 3], 4).tolist()} m is outside the workspace box "
                f"{list(self.lo)}..{list(self.hi)} (base frame); nothing was sent. Check the cell "
                "file's arm.workspace and the camera calibration."
            )
        return T

    def check_points(self, points: np.ndarray, radii: np.ndarray | None, what: str) -> None:
        """Raise WorkspaceError if any sphere (points (N, 3), radii (N,)) leaves the box or
        comes closer to the table than ``clearance``."""
        bad = self.violations(points, radii)
        if bad.any():
            p = np.asarray(points, np.float64).reshape(-1, 3)[np.flatnonzero(bad)[0]]
            raise WorkspaceError(
                f"{what}: the posed hand leaves the workspace or comes within {self.clearance} m "
                f"of the table (e.g. at {np.round(p, 4).tolist()} m, base frame); nothing was "
                "sent. Check arm.workspace, safety.table_z and the calibration."
            )

    def _in_box(self, p: np.ndarray) -> bool:
        return bool(np.all(p >= np.asarray(self.lo)) and np.all(p <= np.asarray(self.hi)))


# ------------------------------------------------------------------------------- protocols
@runtime_checkable
class Arm(Protocol):
    """An arm that moves its TCP (the hand's wrist frame) in its base frame."""

    def pose(self) -> np.ndarray:
        """(4, 4) float64 base → TCP, as the controller reports it."""

    def flange_pose(self) -> np.ndarray:
        """(4, 4) float64 base → flange."""

    def move_linear(
        self, T: np.ndarray, speed: float, acceleration: float, *, timeout: float | None = None
    ) -> None:
        """Linear move of the TCP to ``T`` (4, 4) at ``speed`` m/s, ``acceleration`` m/s²;
        blocks until reached, raises WorkspaceError before sending anything outside the box,
        MotionTimeoutError / SafetyStopError (after stopping) on a timeout or a stop."""

    def servo(self, T: np.ndarray) -> None:
        """One fixed-rate servo step toward ``T`` (call it in a loop; ``stop()`` ends it)."""

    def stop(self) -> None:
        """Decelerate and stop any motion (also ends servoing)."""

    def close(self) -> None: ...

    def __enter__(self) -> Arm: ...

    def __exit__(self, *exc) -> None: ...


@runtime_checkable
class Hand(Protocol):
    """A multi-finger hand in device units (0..1000 per actuator, 1000 = open, HAND_DOF order)."""

    def set_actuators(self, values: Sequence[int]) -> None: ...

    def actuators(self) -> np.ndarray:
        """(6,) int actual positions."""

    def set_forces(self, values: Sequence[int]) -> None: ...

    def forces(self) -> np.ndarray:
        """(6,) int actual forces (device units)."""

    def set_speeds(self, values: Sequence[int]) -> None: ...

    def errors(self) -> np.ndarray:
        """(6,) int error bits per actuator (0 = none)."""

    def status(self) -> np.ndarray:
        """(6,) int STATUS per actuator (``STATUS_*``)."""

    def set_posture(self, posture: Any) -> None:
        """A grasp posture: a {actuator name: units} mapping, a ``Posture`` or 6 numbers."""

    def close(self) -> None: ...


@dataclass
class Frame:
    """One captured depth frame.

    Attributes:
        points: (N, 3) float32 m in the depth optical frame (x right, y down, z forward).
        colors: (N, 3) float32 in [0, 1] (None without a colour stream).
        color_image: (H, W, 3) uint8 RGB (None without one).
        depth_intrinsics, color_intrinsics: (3, 3) float64 K matrices (px); None if absent.
        depth_to_color: (4, 4) float64 extrinsics depth → colour optical frame.
        distortion: the colour stream's distortion coefficients (for calibration).
        timestamp: device time (s).
    """

    points: np.ndarray
    colors: np.ndarray | None = None
    color_image: np.ndarray | None = None
    depth_intrinsics: np.ndarray | None = None
    color_intrinsics: np.ndarray | None = None
    depth_to_color: np.ndarray = field(default_factory=lambda: np.eye(4))
    distortion: np.ndarray | None = None
    timestamp: float = 0.0


@runtime_checkable
class Camera(Protocol):
    def capture(self) -> Frame: ...

    def close(self) -> None: ...


def actuator_vector(posture: Any) -> np.ndarray:
    """(6,) int device units of ``posture``: a mapping {actuator: units} (``HAND_DOF`` names),
    an object with ``.actuators`` (the SDK's ``Posture``) or a sequence of 6 numbers."""
    acts = getattr(posture, "actuators", posture)
    if isinstance(acts, dict):
        missing = [n for n in HAND_DOF if n not in acts]
        if missing:
            raise ValueError(f"posture lacks actuators {missing} (needs {list(HAND_DOF)})")
        acts = [acts[n] for n in HAND_DOF]
    v = np.rint(np.asarray(acts, np.float64).reshape(-1)).astype(int)
    if v.shape != (6,):
        raise ValueError(f"a posture has 6 actuator values, got {v.shape[0]}")
    return np.clip(v, 0, 1000)


class ArmBase(abc.ABC):
    """Shared part of the arm adapters: the workspace check and the context manager."""

    workspace: Workspace

    def check_target(self, T: np.ndarray, what: str = "target") -> np.ndarray:
        return self.workspace.check(T, what)

    @abc.abstractmethod
    def stop(self) -> None: ...

    @abc.abstractmethod
    def close(self) -> None: ...

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.stop()
        finally:
            self.close()

    @staticmethod
    def motion_timeout(distance: float, speed: float, acceleration: float) -> float:
        """A generous bound (s) for a linear move: twice the trapezoid time plus 2 s."""
        speed, acceleration = max(speed, 1e-3), max(acceleration, 1e-3)
        t = distance / speed + speed / acceleration
        return 2.0 * t + 2.0
