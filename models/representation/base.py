"""The circular antipodal representation: the array type every representation model returns.

For each of M grasp points (seeds) and its approach view, an A×D grid of antipodal scores and
minimum antipodal widths over in-plane angles θ_a = a·π/A and depths past the grasp point
(docs/design.md §4, §5). Frames follow GraspNet-1Billion: x = approach (into the object),
y = closing, z = x × y; rotation matrices hold the frame axes as columns, in the cloud frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NUM_ANGLES = 12
DEPTHS = np.array([0.01, 0.02, 0.03, 0.04, 0.05], np.float32)  # metres past the grasp point


def grasp_angles(num_angles: int = NUM_ANGLES) -> np.ndarray:
    """In-plane angles θ_a = a·π/A, shape (A,), float32 radians."""
    return (np.arange(num_angles, dtype=np.float64) * np.pi / num_angles).astype(np.float32)


def view_axes(views: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The angle-0 grasp frame of unit approach views, graspnetAPI's construction.

    Args:
        views: (N,3) approach directions (need not be unit).

    Returns:
        ``(x, y, z)``, each (N,3) float64 unit vectors: x = view, y = [-x1, x0, 0] normalised
        (or [0,1,0] where that vanishes, i.e. a view along ±z), z = x × y.
    """
    v = np.asarray(views, dtype=np.float64).reshape(-1, 3)
    x = v / np.linalg.norm(v, axis=1, keepdims=True)
    y = np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1)
    ny = np.linalg.norm(y, axis=1, keepdims=True)
    # graspnetAPI tests for an exact zero; a tolerance keeps near-vertical views from amplifying
    # rounding noise into an arbitrary y axis.
    degenerate = ny[:, 0] < 1e-9
    y = np.where(degenerate[:, None], np.array([0.0, 1.0, 0.0]), y / np.maximum(ny, 1e-300))
    z = np.cross(x, y)
    return x, y, z


def grasp_rotation(views: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Grasp rotations from approach views and in-plane angles (graspnetAPI's
    ``viewpoint_params_to_matrix``).

    Args:
        views: (N,3) approach directions, cloud frame.
        angles: (N,) in-plane rotations about the approach axis, radians.

    Returns:
        (N,3,3) float32 rotations ``R_view @ Rx(angle)``; columns are the grasp axes
        (x approach, y closing, z = x × y).
    """
    x, y, z = view_axes(views)
    ang = np.asarray(angles, dtype=np.float64).reshape(-1)
    c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
    # Columns of R_view @ [[1,0,0],[0,c,-s],[0,s,c]].
    return np.stack([x, c * y + s * z, -s * y + c * z], axis=2).astype(np.float32)


@dataclass
class Representation:
    """Circular antipodal representation of M seeds.

    Attributes:
        points: (M,3) float32 grasp points (seeds), cloud frame, metres.
        views: (M,3) float32 unit approach directions (into the object), best view per seed.
        scores: (M,A,D) float32 antipodal scores in [0,1]; 0 = infeasible.
        widths: (M,A,D) float32 minimum antipodal widths, metres, capped at ``max_width``.
        angles: (A,) float32 in-plane angles θ_a = a·π/A, radians.
        depths: (D,) float32 depths past the grasp point, metres.
        seed_index: (M,) int64 index of each seed in the input points.
        max_width: the widest opening the widths are capped at, metres.
    """

    points: np.ndarray
    views: np.ndarray
    scores: np.ndarray
    widths: np.ndarray
    angles: np.ndarray
    depths: np.ndarray
    seed_index: np.ndarray
    max_width: float

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def num_angles(self) -> int:
        return int(self.angles.shape[0])

    @property
    def num_depths(self) -> int:
        return int(self.depths.shape[0])

    def rotations(self, angle_index: np.ndarray | None = None) -> np.ndarray:
        """Grasp rotations of the seeds.

        Args:
            angle_index: None for every angle, or (M,) int angle index per seed.

        Returns:
            (M,A,3,3) float32 for all angles, or (M,3,3) for one angle per seed.
        """
        m, a = len(self), self.num_angles
        if angle_index is None:
            views = np.repeat(self.views, a, axis=0)
            angles = np.tile(self.angles, m)
            return grasp_rotation(views, angles).reshape(m, a, 3, 3)
        idx = np.asarray(angle_index, dtype=np.int64).reshape(-1)
        if idx.shape[0] != m:
            raise ValueError(f"angle_index has {idx.shape[0]} entries for {m} seeds")
        return grasp_rotation(self.views, self.angles[idx])

    def features(self) -> np.ndarray:
        """Decision-model input, (M,A,D,2) float32: scores, then widths / max_width."""
        return np.stack([self.scores, self.widths / np.float32(self.max_width)], axis=-1).astype(
            np.float32, copy=False
        )

    def subset(self, idx: np.ndarray | slice) -> Representation:
        """The representation of the seeds selected by ``idx`` (indices, mask or slice)."""
        return Representation(
            points=self.points[idx],
            views=self.views[idx],
            scores=self.scores[idx],
            widths=self.widths[idx],
            angles=self.angles,
            depths=self.depths,
            seed_index=self.seed_index[idx],
            max_width=self.max_width,
        )
