"""Camera calibration of a cell: ChArUco board detection and OpenCV's hand–eye solver.

OpenCV is pinned to ``opencv-contrib-python-headless==4.14.0.94``: the 5.0 wheels dropped
``calibrateHandEye`` from the Python bindings. The board uses OpenCV's current ChArUco API
(``cv2.aruco.CharucoBoard``, ``CharucoDetector.detectBoard``, ``board.matchImagePoints``, then
``cv2.solvePnP``).

Pairs: at N arm poses (15 or more, varied in rotation by 30° or more about at least two axes),
record the flange pose (base → flange, from the arm) and the board pose (board → camera, from
``detect_board``).

* Eye-in-hand (camera on the wrist, board fixed on the table): ``calibrateHandEye`` takes
  gripper → base = the flange poses and target → camera = the board poses, and returns camera
  → gripper = **camera → flange**.
* Eye-to-hand (camera on a stand, board held by the hand): the same solver with the robot poses
  inverted (base → gripper) returns **camera → base**.

The residual is the spread of the implied constant transform (board → flange for eye-to-hand,
board → base for eye-in-hand) over the pairs: mean translation (m) and rotation (rad) error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import RobotError, require

__all__ = [
    "BoardSpec",
    "CalibrationResult",
    "detect_board",
    "hand_eye",
    "render_board",
]

OPENCV_PIN = "opencv-contrib-python-headless==4.14.0.94"


def _cv2():
    return require("cv2", OPENCV_PIN)


@dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board: ``squares`` (columns, rows), ``square`` and ``marker`` sizes (m), the
    ArUco ``dictionary`` name (``DICT_5X5_100``...)."""

    squares: tuple[int, int] = (7, 5)
    square: float = 0.04
    marker: float = 0.03
    dictionary: str = "DICT_5X5_100"

    def board(self):
        cv2 = _cv2()
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(tuple(self.squares), self.square, self.marker, d)


def _T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, np.float64).reshape(3, 3)
    T[:3, 3] = np.asarray(t, np.float64).reshape(3)
    return T


def render_board(spec: BoardSpec, pixels_per_square: int = 80) -> np.ndarray:
    """(H, W) uint8 image of the board (print it at ``spec.square`` m per square)."""
    cx, cy = spec.squares
    return spec.board().generateImage((cx * pixels_per_square, cy * pixels_per_square))


def detect_board(
    image: np.ndarray, K: np.ndarray, dist: np.ndarray | None, spec: BoardSpec,
    min_corners: int = 6,
) -> np.ndarray:  # fmt: skip
    """(4, 4) board → camera from one image (H, W) or (H, W, 3) RGB, intrinsics K (3, 3).
    Raises RobotError when fewer than ``min_corners`` ChArUco corners are found."""
    cv2 = _cv2()
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    board = spec.board()
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(gray)
    if ids is None or len(ids) < min_corners:
        n = 0 if ids is None else len(ids)
        raise RobotError(
            f"ChArUco board: {n} corners found (need {min_corners}); check the board is in "
            "view, lit evenly, and matches the spec (squares, sizes, dictionary)"
        )
    obj, img = board.matchImagePoints(corners, ids)
    d = np.zeros(5) if dist is None else np.asarray(dist, np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, img, np.asarray(K, np.float64), d,
                                  flags=cv2.SOLVEPNP_ITERATIVE)  # fmt: skip
    if not ok:
        raise RobotError("ChArUco board: solvePnP failed; check the intrinsics")
    return _T(cv2.Rodrigues(rvec)[0], tvec)


@dataclass
class CalibrationResult:
    """``transform`` (4, 4): camera → flange (eye-in-hand) or camera → base (eye-to-hand);
    residual_m / residual_rad: mean spread over the pairs; n: pairs used."""

    transform: np.ndarray
    mount: str
    residual_m: float
    residual_rad: float
    n: int


def _angle(R: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


def hand_eye(
    flange_poses: Sequence[np.ndarray],
    board_poses: Sequence[np.ndarray],
    mount: str,
    method: str = "PARK",
) -> CalibrationResult:
    """Solve the camera transform from pairs (base → flange (4, 4), board → camera (4, 4)).

    ``mount``: ``wrist`` (eye-in-hand) or ``stand`` (eye-to-hand); ``method``: TSAI, PARK,
    HORAUD, ANDREFF or DANIILIDIS (OpenCV's ``CALIB_HAND_EYE_*``)."""
    cv2 = _cv2()
    F = [np.asarray(T, np.float64) for T in flange_poses]
    B = [np.asarray(T, np.float64) for T in board_poses]
    if len(F) != len(B) or len(F) < 3:
        raise RobotError(f"hand–eye needs >= 3 pairs of equal count, got {len(F)} / {len(B)}")
    if mount not in ("wrist", "stand"):
        raise ValueError("mount is 'wrist' (eye-in-hand) or 'stand' (eye-to-hand)")
    G = F if mount == "wrist" else [np.linalg.inv(T) for T in F]
    X = _T(*cv2.calibrateHandEye(
        [T[:3, :3] for T in G], [T[:3, 3] for T in G],
        [T[:3, :3] for T in B], [T[:3, 3] for T in B],
        method=getattr(cv2, f"CALIB_HAND_EYE_{method.upper()}"),
    ))  # fmt: skip
    # The constant the pairs imply: board → base (wrist) or board → flange (stand).
    C = [G[i] @ X @ B[i] for i in range(len(F))]
    C0 = C[0]
    # mean over pairs of the distance to their average (a rotation-robust centre: the first)
    tc = np.mean([c[:3, 3] for c in C], axis=0)
    res_t = float(np.mean([np.linalg.norm(c[:3, 3] - tc) for c in C]))
    res_r = float(np.mean([_angle(C0[:3, :3].T @ c[:3, :3]) for c in C]))
    return CalibrationResult(X, mount, res_t, res_r, len(F))
