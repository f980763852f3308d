"""Arm kinematics from the makers' published parameters, solved with ikpy.

* UR5 and UR5e: Universal Robots' published DH parameters (d1, a2, a3, d4, d5, d6;
  alpha = π/2, 0, 0, π/2, −π/2, 0). The DH frame 0 **is** the controller's ``base`` frame, the
  one ``getActualTCPPose`` reports in. A URDF's ``base_link`` (ur_description) is the same frame
  turned half a turn about z: ``T_base_link = BASE_LINK_FROM_BASE @ T_base``. Mixing the two
  mirrors x and y, which is why the chain here is built from the DH table, not from a URDF.
* Flexiv Rizon 4: the joint origins and axes of flexiv_description's ``rizon4`` URDF (its base
  frame is the robot's world frame the RDK reports in) up to the flange.

The cell's flange → TCP transform is appended as a fixed last link, so FK and IK are for the
hand's wrist frame directly. Metres, radians; poses (4, 4) float64.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .errors import UnreachableError, require

__all__ = ["ARMS", "ArmKinematics", "BASE_LINK_FROM_BASE", "ur_dh"]

#: base_link (URDF) ← base (UR controller): a half turn about z
BASE_LINK_FROM_BASE = np.diag([-1.0, -1.0, 1.0, 1.0])

# Universal Robots' published DH parameters (m): d1, a2, a3, d4, d5, d6
_UR_DH = {
    "ur5": (0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823),
    "ur5e": (0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996),
}
_UR_ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)
_UR_LIMITS = [(-2 * np.pi, 2 * np.pi)] * 2 + [(-np.pi, np.pi)] + [(-2 * np.pi, 2 * np.pi)] * 3

# flexiv_description rizon4: (xyz, rpy, axis, limits) per joint, then the flange
_PI = np.pi
_RIZON4 = [
    ((0.0, 0.0, 0.155), (0, 0, -_PI), (0, 0, 1), (-2.7925, 2.7925)),
    ((0.0, 0.03, 0.210), (0, 0, 0), (0, 1, 0), (-2.2689, 2.2689)),
    ((0.0, 0.035, 0.205), (0, 0, 0), (0, 0, 1), (-2.9671, 2.9671)),
    ((-0.02, -0.03, 0.19), (0, 0, -_PI), (0, 1, 0), (-1.8675, 2.6878)),
    ((-0.02, 0.025, 0.195), (0, 0, -_PI), (0, 0, 1), (-2.9671, 2.9671)),
    ((0.0, 0.03, 0.19), (0, 0, 0), (0, 1, 0), (-1.3963, 4.5379)),
    ((-0.055, 0.070, 0.11), (0, -_PI / 2, 0), (0, 0, 1), (-2.9671, 2.9671)),
]
_RIZON4_FLANGE = ((0.0, 0.0, 0.081), (0, 0, -_PI))

ARMS = ("ur5", "ur5e", "rizon4")


def ur_dh(model: str) -> list[tuple[float, float, float]]:
    """[(d, a, alpha)] per joint of a UR model (standard DH)."""
    d1, a2, a3, d4, d5, d6 = _UR_DH[model]
    d = (d1, 0.0, 0.0, d4, d5, d6)
    a = (0.0, a2, a3, 0.0, 0.0, 0.0)
    return list(zip(d, a, _UR_ALPHA, strict=True))


def _rpy(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_euler("xyz")  # URDF rpy: extrinsic x, y, z


@dataclass
class ArmKinematics:
    """FK / IK of one arm model with a TCP.

    Args:
        model: ``ur5``, ``ur5e`` or ``rizon4``.
        tcp: (4, 4) flange → TCP (identity: the flange).
        position_tolerance, angle_tolerance: an IK answer farther than this from its target
            (m, rad) counts as unreachable.
    """

    model: str
    tcp: np.ndarray | None = None
    position_tolerance: float = 1e-3
    angle_tolerance: float = 1e-2

    def __post_init__(self) -> None:
        if self.model not in ARMS:
            raise ValueError(f"unknown arm model {self.model!r}; choose from {list(ARMS)}")
        self.tcp = np.eye(4) if self.tcp is None else np.asarray(self.tcp, np.float64)

    @cached_property
    def chain(self):
        ik_chain = require("ikpy.chain", "ikpy>=3.4")
        ik_link = require("ikpy.link", "ikpy>=3.4")
        def L(*args, **kw):  # numeric link matrices: the symbolic (sympy) ones take seconds
            return ik_link.URDFLink(*args, use_symbolic_matrix=False, **kw)

        links = [ik_link.OriginLink()]
        if self.model.startswith("ur"):
            fixed = [(np.zeros(3), np.zeros(3))]  # joint 1 sits at the base origin
            for d, a, alpha in ur_dh(self.model):
                fixed.append((np.array([a, 0.0, d]), np.array([alpha, 0.0, 0.0])))
            for i in range(6):
                t, r = fixed[i]
                links.append(L(f"joint{i + 1}", t, r, rotation=np.array([0.0, 0.0, 1.0]),
                               bounds=_UR_LIMITS[i]))  # fmt: skip
            t, r = fixed[6]
            links.append(L("flange", t, r, joint_type="fixed"))
        else:
            for i, (xyz, rpy, axis, lim) in enumerate(_RIZON4):
                links.append(L(f"joint{i + 1}", np.array(xyz, float), np.array(rpy, float),
                               rotation=np.array(axis, float), bounds=lim))  # fmt: skip
            xyz, rpy = _RIZON4_FLANGE
            links.append(L("flange", np.array(xyz, float), np.array(rpy, float),
                           joint_type="fixed"))  # fmt: skip
        links.append(L("tcp", self.tcp[:3, 3].copy(), _rpy(self.tcp[:3, :3]), joint_type="fixed"))
        mask = [getattr(lk, "joint_type", "fixed") == "revolute" for lk in links]
        return ik_chain.Chain(links, active_links_mask=mask, name=self.model)

    @property
    def dof(self) -> int:
        return 6 if self.model.startswith("ur") else 7

    def _full(self, q: np.ndarray) -> np.ndarray:
        full = np.zeros(len(self.chain.links))
        full[1 : 1 + self.dof] = q
        return full

    def forward(self, q: np.ndarray) -> np.ndarray:
        """(dof,) rad → (4, 4) base → TCP."""
        return np.asarray(self.chain.forward_kinematics(self._full(np.asarray(q, float))))

    def error(self, q: np.ndarray, T: np.ndarray) -> tuple[float, float]:
        """(position m, angle rad) between FK(q) and T."""
        F = self.forward(q)
        c = (np.trace(F[:3, :3].T @ T[:3, :3]) - 1.0) / 2.0
        return float(np.linalg.norm(F[:3, 3] - T[:3, 3])), float(np.arccos(np.clip(c, -1, 1)))

    def inverse(self, T: np.ndarray, q0: np.ndarray | None = None, restarts: int = 3) -> np.ndarray:
        """(dof,) rad reaching ``T`` (4, 4) base → TCP within the limits, starting near ``q0``
        (then from seeded random starts); UnreachableError if none is within tolerance."""
        T = np.asarray(T, np.float64)
        rng = np.random.default_rng(0)
        bounds = np.array([lk.bounds for lk in self.chain.links[1 : 1 + self.dof]], float)
        starts = [np.zeros(self.dof) if q0 is None else np.asarray(q0, float)]
        starts += [rng.uniform(np.maximum(bounds[:, 0], -np.pi), np.minimum(bounds[:, 1], np.pi))
                   for _ in range(restarts)]  # fmt: skip
        best = None
        for s in starts:
            sol = self.chain.inverse_kinematics_frame(
                T, initial_position=self._full(np.clip(s, bounds[:, 0], bounds[:, 1])),
                orientation_mode="all",
            )  # fmt: skip
            q = np.asarray(sol)[1 : 1 + self.dof]
            dp, da = self.error(q, T)
            if dp <= self.position_tolerance and da <= self.angle_tolerance:
                return q
            if best is None or dp + 0.1 * da < best[0]:
                best = (dp + 0.1 * da, dp, da)
        raise UnreachableError(
            f"{self.model}: no IK solution for the TCP at {np.round(T[:3, 3], 3).tolist()} m "
            f"(best {best[1] * 1000:.1f} mm / {np.degrees(best[2]):.1f}° off); the target is "
            "out of reach or needs a wrist flip"
        )

    def reachable(self, T: np.ndarray, q0: np.ndarray | None = None) -> np.ndarray | None:
        """IK solution or None."""
        try:
            return self.inverse(T, q0)
        except UnreachableError:
            return None
