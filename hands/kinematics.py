"""Batched forward kinematics, joint couplings and the actuator map of a hand profile.

Joint arrays ``q`` are (K, J) in the profile's joint order (actuated and coupled joints alike;
radians or metres). Link frames are (K, L, 4, 4) homogeneous transforms of each link's frame in
the wrist frame, in the profile's link order. Everything is vectorised over K; the only Python
loop runs over the (few) links of the tree. Computed in float64.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .profile import HandProfile


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (..., 3) rad -> rotation matrices (..., 3, 3): Rz(y) @ Ry(p) @ Rx(r)."""
    rpy = np.asarray(rpy, np.float64)
    cr, cp, cy = np.cos(rpy[..., 0]), np.cos(rpy[..., 1]), np.cos(rpy[..., 2])
    sr, sp, sy = np.sin(rpy[..., 0]), np.sin(rpy[..., 1]), np.sin(rpy[..., 2])
    R = np.empty(rpy.shape[:-1] + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def axis_angle_matrix(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations about one unit ``axis`` (3,) by ``angle`` (K,) rad -> (K, 3, 3) (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def transform(xyz: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    """(3,) m, (3,) rad -> (4, 4) homogeneous transform."""
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(np.asarray(rpy, np.float64))
    T[:3, 3] = xyz
    return T


@dataclass(frozen=True)
class Chain:
    """The profile's joint tree flattened into arrays, ready for batched FK."""

    link_names: list[str]
    joint_names: list[str]
    order: list[int]  # link indices, parents before children
    parent: np.ndarray  # (L,) parent link index, -1 = fixed to the wrist
    joint: np.ndarray  # (L,) index of the joint moving the link, -1 = rigidly attached
    origin: np.ndarray  # (L, 4, 4) joint frame (or fixed offset) in the parent frame
    axis: np.ndarray  # (L, 3) unit joint axis in the joint frame
    prismatic: np.ndarray  # (L,) bool
    lower: np.ndarray  # (J,) joint limits
    upper: np.ndarray  # (J,)
    open: np.ndarray  # (J,) joint value of the open hand
    closed: np.ndarray  # (J,) the other limit
    mimic_src: np.ndarray  # (J,) source joint index, -1 = actuated
    mimic_mul: np.ndarray  # (J,)
    mimic_off: np.ndarray  # (J,)
    act_joint: np.ndarray  # (n_act,) joint index driven by each actuator, device order
    act_open: np.ndarray  # (n_act,) device value at the joint's open limit
    act_closed: np.ndarray  # (n_act,) device value at the other limit

    @property
    def actuated(self) -> np.ndarray:
        """(J,) bool: the joint is driven directly (not coupled)."""
        return self.mimic_src < 0

    @staticmethod
    def from_profile(p: HandProfile) -> Chain:
        links = [ln.name for ln in p.links]
        li = {n: i for i, n in enumerate(links)}
        jnames = [j.name for j in p.joints]
        ji = {n: i for i, n in enumerate(jnames)}
        L, J = len(links), len(jnames)
        parent = -np.ones(L, int)
        joint = -np.ones(L, int)
        origin = np.tile(np.eye(4), (L, 1, 1))
        axis = np.zeros((L, 3))
        prismatic = np.zeros(L, bool)
        for k, j in enumerate(p.joints):
            c = li[j.child]
            parent[c], joint[c] = li[j.parent], k
            origin[c] = transform(np.array(j.origin.xyz), np.array(j.origin.rpy))
            axis[c] = np.array(j.axis) / np.linalg.norm(j.axis)
            prismatic[c] = j.type == "prismatic"
        order: list[int] = []
        done = set()
        while len(order) < L:  # the profile validator guarantees a tree, so this terminates
            for i in range(L):
                if i not in done and (parent[i] < 0 or parent[i] in done):
                    order.append(i)
                    done.add(i)
        lower = np.array([j.limits[0] for j in p.joints], np.float64).reshape(J)
        upper = np.array([j.limits[1] for j in p.joints], np.float64).reshape(J)
        opn = np.array([j.open for j in p.joints], np.float64).reshape(J)
        closed = np.where(opn == lower, upper, lower)
        src = np.array([ji[j.mimic.joint] if j.mimic else -1 for j in p.joints], int).reshape(J)
        mul = np.array([j.mimic.multiplier if j.mimic else 1.0 for j in p.joints]).reshape(J)
        off = np.array([j.mimic.offset if j.mimic else 0.0 for j in p.joints]).reshape(J)
        aj = np.array([ji[a.joint] for a in p.actuators], int)
        ao = np.array([a.open_value for a in p.actuators], np.float64)
        ac = np.array(
            [a.range[1] if a.open_value == a.range[0] else a.range[0] for a in p.actuators],
            np.float64,
        )
        return Chain(
            links, jnames, order, parent, joint, origin, axis, prismatic,
            lower, upper, opn, closed, src, mul, off, aj, ao, ac,
        )  # fmt: skip


_CHAINS: dict[int, tuple[HandProfile, Chain]] = {}


def chain_of(p: HandProfile) -> Chain:
    """The (cached) flattened chain of a profile."""
    hit = _CHAINS.get(id(p))
    if hit is None or hit[0] is not p:
        hit = (p, Chain.from_profile(p))
        _CHAINS[id(p)] = hit
    return hit[1]


def _as_batch(x: np.ndarray, n: int, what: str) -> np.ndarray:
    x = np.asarray(x, np.float64)
    if x.ndim == 1:
        x = x[None]
    if x.ndim != 2 or x.shape[1] != n:
        raise ValueError(f"{what} must be (K, {n}), got {x.shape}")
    return x


def apply_couplings(chain: Chain, q: np.ndarray) -> np.ndarray:
    """(K, J) joints -> (K, J) with every coupled joint recomputed from its actuated source
    (``multiplier * q_src + offset``, clipped to its limits); actuated columns pass through."""
    q = _as_batch(q, len(chain.joint_names), "q").copy()
    m = ~chain.actuated
    if m.any():
        coupled = chain.mimic_mul[m] * q[:, chain.mimic_src[m]] + chain.mimic_off[m]
        q[:, m] = np.clip(coupled, chain.lower[m], chain.upper[m])
    return q


def forward_kinematics(profile: HandProfile | Chain, q: np.ndarray) -> np.ndarray:
    """Link frames of a posture batch.

    Args:
        profile: the hand profile (or its chain).
        q: (K, J) joint values (rad / m), profile joint order; coupled columns are recomputed.

    Returns:
        (K, L, 4, 4) float64: each link's frame in the wrist frame, profile link order.
    """
    chain = profile if isinstance(profile, Chain) else chain_of(profile)
    q = apply_couplings(chain, q)
    K, L = q.shape[0], len(chain.link_names)
    T = np.empty((K, L, 4, 4))
    for i in chain.order:
        base = chain.origin[i] if chain.parent[i] < 0 else T[:, chain.parent[i]] @ chain.origin[i]
        j = chain.joint[i]
        if j < 0:
            T[:, i] = base
            continue
        M = np.tile(np.eye(4), (K, 1, 1))
        if chain.prismatic[i]:
            M[:, :3, 3] = q[:, j, None] * chain.axis[i]
        else:
            M[:, :3, :3] = axis_angle_matrix(chain.axis[i], q[:, j])
        T[:, i] = base @ M
    return T


def joints_to_actuators(profile: HandProfile | Chain, q: np.ndarray) -> np.ndarray:
    """(K, J) joints (rad / m) -> (K, n_act) device units, device order.

    Linear: the joint's open limit maps to the actuator's ``open_value`` (Inspire: 1000 = open)
    and the closed limit to the other end; clipped to the device range. Not rounded, so the map
    round-trips; round when writing integer registers.
    """
    chain = profile if isinstance(profile, Chain) else chain_of(profile)
    q = _as_batch(q, len(chain.joint_names), "q")
    j = chain.act_joint
    frac = (q[:, j] - chain.closed[j]) / (chain.open[j] - chain.closed[j])  # 0 closed, 1 open
    u = chain.act_closed + np.clip(frac, 0.0, 1.0) * (chain.act_open - chain.act_closed)
    return u.astype(np.float32)


def actuators_to_joints(profile: HandProfile | Chain, u: np.ndarray) -> np.ndarray:
    """(K, n_act) device units -> (K, J) joints (rad / m) with couplings applied.

    Joints that no actuator drives stay at their open value.
    """
    chain = profile if isinstance(profile, Chain) else chain_of(profile)
    u = _as_batch(u, len(chain.act_joint), "u")
    frac = np.clip((u - chain.act_closed) / (chain.act_open - chain.act_closed), 0.0, 1.0)
    q = np.tile(chain.open, (u.shape[0], 1))
    j = chain.act_joint
    q[:, j] = chain.closed[j] + frac * (chain.open[j] - chain.closed[j])
    return apply_couplings(chain, q).astype(np.float32)
