"""An array-backed collection of multi-finger grasps (graspnetAPI's GraspGroup, for hands).

One row per grasp; every field is an array with the grasp axis first, so sorting, NMS and
selection are single fancy-indexing operations. Cloud frame, metres, radians.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scipy.spatial.transform import Rotation

#: graspnetAPI's gripper height (m), written into the 17-column export.
GRASPNET_HEIGHT = 0.02
#: NMS radii: a grasp within both of a better kept one is suppressed (graspnetAPI's rule).
NMS_TRANSLATION = 0.02
NMS_ROTATION = float(np.deg2rad(30.0))


def near_pairs(
    t: np.ndarray,
    R: np.ndarray,
    other_t: np.ndarray,
    other_R: np.ndarray,
    translation: float = NMS_TRANSLATION,
    rotation: float = NMS_ROTATION,
) -> np.ndarray:
    """(K,P) bool: grasp k (t (K,3) m, R (K,3,3)) lies within `translation` (m) of grasp p's
    point (other_t (P,3)) and `rotation` (rad) of its frame (other_R (P,3,3)): NMS's rule."""
    d = np.linalg.norm(t[:, None] - other_t[None], axis=-1)
    # Angle between rotations from the trace of R_k^T R_p.
    tr = np.einsum("kab,pab->kp", R, other_R)
    ang = np.arccos(np.clip((tr - 1) / 2, -1, 1))
    return (d < translation) & (ang < rotation)


def greedy_keep(near: np.ndarray, limit: int | None = None) -> np.ndarray:
    """(K,) bool: greedy NMS over rows already sorted best first, ``near`` (K,K) symmetric
    ``near_pairs``: a row is kept unless a kept better row is near it; at most ``limit`` kept
    (the rest then False)."""
    keep = np.zeros(len(near), bool)
    blocked = np.zeros(len(near), bool)
    kept = 0
    for i in range(len(near)):
        if blocked[i]:
            continue
        keep[i] = True
        kept += 1
        if kept == limit:
            break
        blocked |= near[i]
    return keep


@dataclass
class GraspArray:
    score: np.ndarray  # (K,) ranking score in [0,1]
    antipodal_score: np.ndarray  # (K,) representation score of the parallel grasp
    type_index: np.ndarray  # (K,) int
    angle_index: np.ndarray  # (K,) int
    depth_index: np.ndarray  # (K,) int
    seed: np.ndarray  # (K,) int, row of the representation
    width: np.ndarray  # (K,) m opening width: the symmetric opening the hand needs, centred
    # on the grasp point (2·max contact offset + margin; what the pre-shape opens to)
    depth: np.ndarray  # (K,) m
    rotation: np.ndarray  # (K,3,3) grasp frame (x approach, y closing)
    translation: np.ndarray  # (K,3) grasp point
    wrist: np.ndarray  # (K,4,4) wrist pose at the grasp
    pregrasp: np.ndarray  # (K,4,4) wrist pose at the start of the approach
    q_preshape: np.ndarray  # (K,J) rad
    q_grasp: np.ndarray  # (K,J) rad
    collision_free: np.ndarray  # (K,) bool
    features: np.ndarray  # (K,A,D,2) representation of the seed
    contact_width: np.ndarray  # (K,) m between the two contacts along y; NaN until measured

    def __len__(self) -> int:
        return len(self.score)

    def take(self, idx) -> GraspArray:
        """A new GraspArray with rows idx (indices or boolean mask)."""
        return GraspArray(**{f.name: getattr(self, f.name)[idx] for f in fields(self)})

    @staticmethod
    def concatenate(parts: list[GraspArray]) -> GraspArray:
        return GraspArray(
            **{
                f.name: np.concatenate([getattr(p, f.name) for p in parts])
                for f in fields(GraspArray)
            }
        )

    def sorted(self) -> GraspArray:
        """Rows by descending score (stable, so ties keep candidate order)."""
        return self.take(np.argsort(-self.score, kind="stable"))

    def nms(
        self, translation: float = NMS_TRANSLATION, rotation: float = NMS_ROTATION
    ) -> GraspArray:
        """Greedy non-maximum suppression on already sorted rows.

        A grasp is dropped when a better kept one lies within `translation` (m) of its grasp
        point and `rotation` (rad) of its frame, the same rule graspnetAPI applies.
        """
        if len(self) <= 1:
            return self
        t, R = self.translation, self.rotation
        return self.take(greedy_keep(near_pairs(t, R, t, R, translation, rotation)))

    def to_graspnet_array(self) -> np.ndarray:
        """(K,17) graspnetAPI GraspGroup rows: score, width, height, depth, R (9, row-major),
        t (3), object_id (-1: unknown)."""
        K = len(self)
        out = np.zeros((K, 17), np.float32)
        out[:, 0] = self.score
        out[:, 1] = self.width
        out[:, 2] = GRASPNET_HEIGHT
        out[:, 3] = self.depth
        out[:, 4:13] = self.rotation.reshape(K, 9)
        out[:, 13:16] = self.translation
        out[:, 16] = -1
        return out


def pose_dict(T: np.ndarray) -> dict:
    """A 4×4 pose in the wire format of docs/design.md §4: position, rotation, quaternion."""
    R = T[:3, :3].astype(np.float64)
    return {
        "position": [float(v) for v in T[:3, 3]],
        "rotation": [[float(v) for v in row] for row in R],
        "quaternion": [float(v) for v in Rotation.from_matrix(R).as_quat()],
    }


def frame_pose(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(K,4,4) homogeneous poses from rotations (K,3,3) and translations (K,3)."""
    K = len(rotation)
    T = np.zeros((K, 4, 4), np.float64)
    T[:, :3, :3] = rotation
    T[:, :3, 3] = translation
    T[:, 3, 3] = 1
    return T
