"""Raw-point features: the paper's "Point-features" ablation, and the shipped Inspire model.

The ablation feeds the same decision model a learnt embedding of the seed's raw local points
instead of the structured circular antipodal representation. A tiny PointNet (shared per-point
MLP, max-pool, linear) maps the seed's K nearest points in the grasp frame (K×3) to an
A×D×2-shaped tensor, so :class:`~multigrasp.models.decision.DecisionModel` is reused as is and
only the input differs.

A neighbourhood is the seed's K = 128 nearest observed points, one per 5 mm voxel of the raw
cloud (the planner's resolution; the support plane included: it is what the camera saw), in
the seed's angle-0 grasp frame (x along the approach, y along the closing direction of angle 0,
so all A angles are read off one cloud), in units of the hand's max width. Data collection
(``sim collect``) stores it per trial as ``metadata["neighbourhood"]``, a base64 float16 (K,3)
blob (~1 KB) written by :func:`pack_neighbourhood` and read by :func:`unpack_neighbourhood`;
the planner computes the same for every seed when a model's card says ``"input": "points"``
(the shipped Inspire model does: in closed-loop clutter it picked better grasps than the
representation-fed model, bench/RESULTS.md).

``"input": "both"`` (:class:`HybridDecisionModel`) gives the decision model the representation
*and* the point embedding, side by side per (angle, depth) cell: the friction and width the
representation computed exactly, plus what the raw points show that it does not model.
"""

from __future__ import annotations

import base64

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import nn

from multigrasp.models.decision import DecisionModel
from multigrasp.models.voxels import first_per_voxel

#: Points per neighbourhood.
NEIGHBOURS = 128
#: Voxel (m) the raw cloud is thinned to before the nearest points are taken.
NEIGHBOURHOOD_VOXEL = 0.005


def seed_neighbourhoods(
    points: np.ndarray,
    centres: np.ndarray,
    rotations: np.ndarray,
    max_width: float,
    k: int = NEIGHBOURS,
) -> np.ndarray:
    """The ``k`` observed points nearest each seed, in the seed's grasp frame, scaled.

    Args:
        points: (N,3) raw observed points, metres (the frame of ``centres``/``rotations``).
        centres: (M,3) grasp points, metres.
        rotations: (M,3,3) grasp frames (columns: approach, closing at angle 0, their cross).
        max_width: the hand's widest opening, metres (the scale of the representation widths).
        k: neighbours; fewer points are padded by repeating the nearest one (which leaves the
            max-pool unchanged).

    Returns:
        (M,k,3) float32, grasp-frame coordinates / max_width, nearest first.
    """
    return in_grasp_frames(nearest_offsets(points, centres, k), rotations, max_width)


def nearest_offsets(points, centres: np.ndarray, k: int = NEIGHBOURS) -> np.ndarray:
    """(M,k,3) float64: the offsets (m) from each centre (M,3) to its ``k`` nearest points of
    ``points`` (N,3) thinned to one per ``NEIGHBOURHOOD_VOXEL``, nearest first (fewer points:
    the nearest repeated). The part of :func:`seed_neighbourhoods` that needs no grasp frame.
    ``points`` may also be the :func:`neighbour_cloud` of them, built once."""
    cloud, tree = points if isinstance(points, tuple) else neighbour_cloud(points, centres)
    centres = np.asarray(centres, np.float64).reshape(-1, 3)
    kk = min(k, len(cloud))
    _, idx = tree.query(centres, k=kk, workers=-1 if len(centres) > 64 else 1)
    idx = np.asarray(idx).reshape(len(centres), kk)
    rel = cloud[idx] - centres[:, None, :]
    if kk < k:
        rel = np.concatenate([rel, np.repeat(rel[:, :1], k - kk, axis=1)], axis=1)
    return rel


def neighbour_cloud(points: np.ndarray, centres: np.ndarray | None = None):
    """(cloud (P,3) float64, its cKDTree): ``points`` (N,3) m thinned to the first point per
    ``NEIGHBOURHOOD_VOXEL``, where neighbourhoods are looked up (the seeds' own ``centres``
    (M,3) stand in for an empty cloud). No seed is needed, so a plan builds it ahead."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    if len(pts) == 0:
        c = np.asarray(centres, np.float64).reshape(-1, 3) if centres is not None else pts
        pts = c[:1] if len(c) else np.zeros((1, 3))
    cloud = pts[first_per_voxel(pts, NEIGHBOURHOOD_VOXEL)]
    # An unbalanced tree builds in half the time and answers the same nearest points.
    return cloud, cKDTree(cloud, balanced_tree=False)


def in_grasp_frames(offsets: np.ndarray, rotations: np.ndarray, max_width: float) -> np.ndarray:
    """(M,K,3) float32: offsets (M,K,3) m in the grasp frames (M,3,3), / max_width (m)."""
    local = (offsets @ np.asarray(rotations, np.float64)) / max_width  # (M,K,3) @ (M,3,3)
    return local.astype(np.float32)


def pack_neighbourhood(local: np.ndarray) -> str:
    """(K,3) neighbourhood → base64 little-endian float16 (the trial-metadata blob)."""
    return base64.b64encode(np.asarray(local, "<f2").tobytes()).decode("ascii")


def unpack_neighbourhood(blob: str) -> np.ndarray:
    """Inverse of :func:`pack_neighbourhood`: (K,3) float32."""
    return np.frombuffer(base64.b64decode(blob), "<f2").reshape(-1, 3).astype(np.float32)


#: Rows of the PointNet pooled at once: 16 × 128 points × 128 activations (1 MB) stay in a
#: core's cache between the last layer and the max-pool; the whole batch at once goes through
#: memory and took 1.5x as long (the same numbers: rows are independent).
POOL_ROWS = 16


class PointFeatureEncoder(nn.Module):
    """Tiny PointNet: (B,K,3) local points → (B,A,D,2) features in [0,1].

    Per-point MLP 3→64→128 (shared weights, ReLU), max-pool over the K points (order
    invariant), linear 128→A·D·2 and a sigmoid, so the output has the representation's shape
    and range.
    """

    def __init__(self, num_angles: int, num_depths: int, width: int = 128):
        super().__init__()
        self.num_angles, self.num_depths = num_angles, num_depths
        self.point_mlp = nn.Sequential(nn.Linear(3, 64), nn.ReLU(), nn.Linear(64, width), nn.ReLU())
        self.out = nn.Linear(width, num_angles * num_depths * 2)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """points: (B,K,3) float32 → (B,A,D,2) float32."""
        # max(relu(h)) == relu(max(h)) exactly (relu is monotonic): pooling first applies the
        # last ReLU to B rows instead of B·K. Rows are pooled POOL_ROWS at a time, so their
        # per-point activations stay in the core's cache between the layer and the pool.
        mlp = self.point_mlp[:-1]
        pooled = torch.relu(torch.cat([mlp(rows).amax(dim=1) for rows in points.split(POOL_ROWS)]))
        return torch.sigmoid(self.out(pooled)).reshape(-1, self.num_angles, self.num_depths, 2)


def rotated_inputs(
    kind: str, inputs: torch.Tensor, shift: torch.Tensor, num_angles: int, num_depths: int
) -> torch.Tensor:
    """Model inputs of the same seeds turned about their approach axis by ``shift`` angle steps.

    Turning the observed points by Δ = k·π/A about the grasp frame's x axis turns every grasp
    with them: what angle a saw, angle a + k sees. So a trial tried at angle a is also a trial
    of the turned neighbourhood at angle a + k, with the same outcome (training augmentation;
    exact for the local geometry, approximate where gravity and the camera's view matter).
    Keep a + k in [0, A): past π the hand would be turned half a revolution relative to the
    object, which is another grasp for a hand whose thumb opposes its fingers.

    Args:
        kind: the model input (``"representation"``, ``"points"``, ``"both"``).
        inputs: (B,...) what :func:`model_inputs` gives, as a float32 tensor.
        shift: (B,) int64 angle steps k.
        num_angles, num_depths: A and D.

    Returns:
        (B,...) float32, same shape: points turned by R_x(k·π/A); representation cells moved
        from angle j to j + k (circularly: an antipodal cell is the same at θ and θ + π).
    """
    b = inputs.shape[0]
    if kind == "representation":
        return _rolled(inputs, shift, num_angles)
    points, rep = inputs, None
    if kind != "points":
        points, rep = split_joint_inputs(inputs, num_angles, num_depths)
    theta = shift.to(torch.float32) * (torch.pi / num_angles)
    cos, sin = torch.cos(theta)[:, None], torch.sin(theta)[:, None]
    y, z = points[..., 1], points[..., 2]
    turned = torch.stack([points[..., 0], cos * y - sin * z, sin * y + cos * z], dim=-1)
    if rep is None:
        return turned
    return torch.cat([turned.reshape(b, -1), _rolled(rep, shift, num_angles).reshape(b, -1)], 1)


def _rolled(rep: torch.Tensor, shift: torch.Tensor, num_angles: int) -> torch.Tensor:
    """(B,A,D,2) representations with angle j moved to j + shift (mod A), per row."""
    j = torch.arange(num_angles)
    src = (j[None, :] - shift[:, None]) % num_angles
    return rep[torch.arange(rep.shape[0])[:, None], src]


def model_inputs(kind: str, features: np.ndarray, points: np.ndarray | None) -> np.ndarray:
    """What a model of input ``kind`` reads, from representation features (N,A,D,2) and
    neighbourhoods (N,K,3) (None unless the kind needs them): the features, the points, or
    for ``"both"`` :func:`joint_inputs`."""
    if kind == "representation":
        return features
    if points is None:
        raise ValueError(f"an input={kind!r} model needs the seeds' neighbourhoods")
    return points if kind == "points" else joint_inputs(points, features)


def joint_inputs(points: np.ndarray, features: np.ndarray) -> np.ndarray:
    """(N,K·3 + A·D·2) float32: each row a neighbourhood (K,3) then its representation
    (A,D,2), flattened, so one tensor carries both through batching (``"both"`` models)."""
    n = len(points)
    flat = [np.asarray(points, np.float32).reshape(n, -1), np.asarray(features).reshape(n, -1)]
    return np.concatenate(flat, axis=1).astype(np.float32)


def split_joint_inputs(
    joint: torch.Tensor, num_angles: int, num_depths: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Inverse of :func:`joint_inputs` on a tensor: (B,K·3+A·D·2) → neighbourhoods (B,K,3)
    and representations (B,A,D,2)."""
    b, cells = joint.shape[0], num_angles * num_depths * 2
    rep = joint[:, -cells:].reshape(b, num_angles, num_depths, 2)
    return joint[:, :-cells].reshape(b, -1, 3), rep


def needs_points(kind: str) -> bool:
    """Whether a model of input ``kind`` reads raw neighbourhoods."""
    return kind in (PointDecisionModel.input, HybridDecisionModel.input)


class PointDecisionModel(nn.Module):
    """The ablation's model: :class:`PointFeatureEncoder` then the unchanged decision model,
    trained end to end with the same masked BCE on the tried cell."""

    input = "points"
    #: values per (angle, depth) cell the decision model reads: the embedding's two
    _channels = 2

    def __init__(
        self,
        num_angles: int,
        num_depths: int,
        num_types: int,
        hidden: int = 256,
        angle_shared: bool = False,
    ):
        super().__init__()
        self.num_angles, self.num_depths, self.num_types = num_angles, num_depths, num_types
        self.hidden = hidden
        # The encoder's A×D×2 output has no circular meaning: nothing to share across it.
        if angle_shared:
            raise ValueError("angle sharing needs the representation as input, not points")
        self.angle_shared = False
        self.encoder = PointFeatureEncoder(num_angles, num_depths)
        self.decision = DecisionModel(
            num_angles, num_depths, num_types, hidden, in_channels=self._channels
        )

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """points: (B,K,3) float32 → (B,A,D,C) logits."""
        return self.decision(self.encoder(points))


class HybridDecisionModel(PointDecisionModel):
    """The representation and :class:`PointFeatureEncoder`'s embedding side by side, (A,D,4)
    per seed, into the decision model (``input="both"``), trained end to end."""

    input = "both"
    _channels = 4  # score, width, then the embedding's two

    def forward(self, joint: torch.Tensor) -> torch.Tensor:
        """joint: (B,K·3+A·D·2) float32 (:func:`joint_inputs`) → (B,A,D,C) logits."""
        points, rep = split_joint_inputs(joint, self.num_angles, self.num_depths)
        return self.decision(torch.cat([rep, self.encoder(points)], dim=-1))
