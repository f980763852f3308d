"""The MuJoCo world of a scene (docs/design.md §11): table, objects as free bodies, floating hand.

World frame = the scene's world frame: table top at z = 0, +z up. Each object is a free body made
of its convex parts (mesh geoms, the collision geometry MuJoCo handles natively), with the
object's mass, its inertia from the mesh at uniform density, and its friction; the table is a
box. The hand comes from ``sim.mjcf`` (one source of truth with the planner's geometry).

Objects win contact-parameter ties (``priority``), so a contact between an object and the hand
or the table uses the **object's** friction (0.5..1.0 in the procedural sets) with small
torsional friction: the pads' rubber is already in the object's coefficient.

Between trials the hand is parked far above the table, out of every contact.
"""

from __future__ import annotations

import mujoco
import numpy as np

from multigrasp.hands.hand import Hand

from .mjcf import (
    TIMESTEP,
    WORLD_CONAFFINITY,
    WORLD_CONTYPE,
    _f,
    _quat,
    hand_fragments,
    model_xml,
)
from .objects import SimObject
from .scenes import TABLE_SIZE, TABLE_THICKNESS, Scene

__all__ = ["PARK_POSITION", "SimWorld", "world_mjcf"]

#: where the hand waits between trials (m, world): far above the table, touching nothing
PARK_POSITION = np.array([0.0, 0.0, 5.0])
_REMOVED_Z = -10.0  # m: removed objects float (gravity compensated) below the world, collisionless
_MAX_HULL_VERTICES = 96  # per convex part: caps the collision cost; <= ~0.5 mm on a 4 cm sphere
_TORSION, _ROLL = 0.005, 0.0001  # m: small torsional and rolling friction
_TABLE_FRICTION = 0.5


def _object_xml(i: int, obj: SimObject, pose: np.ndarray) -> tuple[str, str]:
    """(asset xml, body xml) of object i at ``pose`` (4, 4) object -> world."""
    assets, geoms = [], []
    parts = obj.convex_parts or [obj.mesh.convex_hull]
    fr = f"{obj.friction:.9g} {_TORSION} {_ROLL}"
    for k, part in enumerate(parts):
        v = np.asarray(part.convex_hull.vertices, np.float64)
        assets.append(
            f'<mesh name="obj{i}_m{k}" vertex="{_f(v)}" maxhullvert="{_MAX_HULL_VERTICES}"/>'
        )
        geoms.append(
            f'<geom name="obj{i}_g{k}" type="mesh" mesh="obj{i}_m{k}" contype="{WORLD_CONTYPE}" '
            f'conaffinity="{WORLD_CONAFFINITY}" condim="4" priority="1" friction="{fr}" '
            'mass="0"/>'
        )
    mesh = obj.mesh
    # Inertia at the object's uniform density, scaled to its mass (the origin is the COM).
    vol = float(mesh.volume) if mesh.is_volume and mesh.volume > 0 else mesh.convex_hull.volume
    inertia = np.asarray(mesh.moment_inertia if mesh.is_volume else mesh.convex_hull.moment_inertia)
    inertia = inertia * (obj.mass / max(vol, 1e-12))  # trimesh uses density 1
    floor = 1e-9  # kg·m²: keeps tiny or degenerate parts positive definite
    I6 = [inertia[0, 0] + floor, inertia[1, 1] + floor, inertia[2, 2] + floor]
    I6 += [inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    body = (
        f'<body name="obj{i}" pos="{_f(pose[:3, 3])}" quat="{_f(_quat(pose[:3, :3]))}">\n'
        f'  <freejoint name="obj{i}_free"/>\n'
        f'  <inertial pos="0 0 0" mass="{obj.mass:.9g}" fullinertia="{_f(I6)}"/>\n'
        + "\n".join("  " + g for g in geoms)
        + "\n</body>"
    )
    return "\n".join(assets), body


def world_mjcf(scene: Scene, hand: Hand, timestep: float = TIMESTEP) -> str:
    """MJCF text of the scene's table and objects (at ``scene.poses``) plus the hand."""
    h = hand_fragments(hand)
    assets, bodies = [], []
    for i, (o, p) in enumerate(zip(scene.objects, scene.poses, strict=True)):
        a, b = _object_xml(i, o, np.asarray(p, np.float64))
        assets.append(a)
        bodies.append(b)
    hx, hy, hz = TABLE_SIZE[0] / 2, TABLE_SIZE[1] / 2, TABLE_THICKNESS / 2
    head = f"""  <size memory="64M"/>
  <asset>
{chr(10).join(assets)}
  </asset>"""
    size = f"{hx:.9g} {hy:.9g} {hz:.9g}"
    world = f"""    <geom name="table" type="box" pos="0 0 {-hz:.9g}" size="{size}"
      contype="{WORLD_CONTYPE}" conaffinity="{WORLD_CONAFFINITY}" condim="4"
      friction="{_TABLE_FRICTION} {_TORSION} {_ROLL}"/>
{chr(10).join(bodies)}"""
    return model_xml("scene", h, timestep, head=head, world=world)


class SimWorld:
    """A scene in MuJoCo with the hand: build, settle, query, remove objects.

    Attributes:
        model, data: the MuJoCo model and state.
        hand: the ``Hand`` the model was generated from.
        hand_qpos: (J,) int qpos addresses of the hand joints, ``hand.joint_names`` order.
        hand_dof: (J,) int dof addresses of the hand joints.
        finger_act: (n_act,) int actuator ids of the finger servos, ``hand.actuator_names`` order.
        arm_act: (6,) int actuator ids of the wrist servo (x, y, z, rx, ry, rz).
        hand_geoms: (G,) int geom ids of the hand; object_geoms: per object, its geom ids.
        removed: (N,) bool, objects taken off the table by ``remove``.
    """

    def __init__(
        self, scene: Scene, hand: Hand, timestep: float = TIMESTEP, xml: str | None = None
    ):
        self.scene = scene
        self.hand = hand
        self.timestep = float(timestep)
        # xml: the model's MJCF when a caller adds to world_mjcf's (the hand-over's human hand)
        self.model = mujoco.MjModel.from_xml_string(xml or world_mjcf(scene, hand, timestep))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.n_objects = len(scene.objects)
        self.object_bodies = np.array([m.body(f"obj{i}").id for i in range(self.n_objects)], int)
        self.object_qpos = np.array(
            [m.jnt_qposadr[m.joint(f"obj{i}_free").id] for i in range(self.n_objects)], int
        )
        self.object_dof = np.array(
            [m.jnt_dofadr[m.joint(f"obj{i}_free").id] for i in range(self.n_objects)], int
        )
        self.object_geoms = [
            np.flatnonzero(m.geom_bodyid == b) for b in self.object_bodies
        ]  # fmt: skip
        self.geom_object = -np.ones(m.ngeom, int)  # geom id -> object index, -1 otherwise
        for i, g in enumerate(self.object_geoms):
            self.geom_object[g] = i
        self.wrist_body = m.body("hand/wrist_body").id
        self.wrist_qpos = int(m.jnt_qposadr[m.joint("hand/free").id])
        self.wrist_dof = int(m.jnt_dofadr[m.joint("hand/free").id])
        self.target_mocap = int(m.body_mocapid[m.body("hand/target").id])
        hand_bodies = {self.wrist_body} | {
            b for b in range(m.nbody) if m.body(b).name.startswith("hand/")
        }
        self.is_hand_geom = np.isin(m.geom_bodyid, sorted(hand_bodies))
        self.hand_geoms = np.flatnonzero(self.is_hand_geom)
        self.hand_qpos = np.array(
            [m.jnt_qposadr[m.joint(f"hand/{j}").id] for j in hand.joint_names], int
        )
        self.hand_dof = np.array(
            [m.jnt_dofadr[m.joint(f"hand/{j}").id] for j in hand.joint_names], int
        )
        self.finger_act = np.array([m.actuator(f"hand/{a}").id for a in hand.actuator_names], int)
        self.arm_act = np.array(
            [m.actuator(f"hand/arm_{a}").id for a in ("x", "y", "z", "rx", "ry", "rz")], int
        )
        self.act_joint = np.asarray(hand.chain.act_joint, int)  # actuator -> hand joint index
        # Lowest-point queries: the convex parts' hull vertices in each object frame.
        self._obj_vertices = [
            np.concatenate(
                [np.asarray(p.convex_hull.vertices) for p in (o.convex_parts or [o.mesh])]
            )
            for o in scene.objects
        ]
        self.removed = np.zeros(self.n_objects, bool)
        mujoco.mj_resetData(m, self.data)
        self.park_hand()
        mujoco.mj_forward(m, self.data)
        self._snapshot = self.get_state()

    # ------------------------------------------------------------------ state
    def get_state(self) -> np.ndarray:
        """The full physics state (a float64 vector) for ``set_state``."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        s = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, s, spec)
        return s

    def set_state(self, state: np.ndarray) -> None:
        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)

    def healthy(self) -> bool:
        """False when the state holds NaN/inf or MuJoCo raised an instability warning."""
        d = self.data
        bad = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
               mujoco.mjtWarning.mjWARN_BADQVEL)  # fmt: skip
        if any(d.warning[w].number > 0 for w in bad):
            return False
        return bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())

    def recover(self) -> None:
        """Back to the last good snapshot (after ``settle``), warnings cleared."""
        mujoco.mj_resetData(self.model, self.data)
        self.set_state(self._snapshot)

    # ------------------------------------------------------------------ hand
    def set_wrist(self, pose: np.ndarray, target_too: bool = True) -> None:
        """Put the wrist (and its target) at ``pose`` (4, 4) wrist -> world, at rest."""
        d = self.data
        a = self.wrist_qpos
        d.qpos[a : a + 3] = pose[:3, 3]
        d.qpos[a + 3 : a + 7] = _quat(pose[:3, :3])
        d.qvel[self.wrist_dof : self.wrist_dof + 6] = 0.0
        if target_too:
            d.mocap_pos[self.target_mocap] = pose[:3, 3]
            d.mocap_quat[self.target_mocap] = _quat(pose[:3, :3])
        d.ctrl[self.arm_act] = 0.0

    def set_fingers(self, q: np.ndarray) -> None:
        """Joints (J,) rad at rest, servo targets on the actuated ones."""
        d = self.data
        q = np.asarray(q, np.float64).reshape(-1)
        d.qpos[self.hand_qpos] = q
        d.qvel[self.hand_dof] = 0.0
        d.ctrl[self.finger_act] = q[self.act_joint]

    def park_hand(self) -> None:
        """Move the hand, open, far above the table (no contact with anything)."""
        T = np.eye(4)
        T[:3, 3] = PARK_POSITION
        self.set_wrist(T)
        self.set_fingers(self.hand.chain.open)

    def wrist_pose(self) -> np.ndarray:
        """(4, 4) float64 wrist -> world."""
        b = self.wrist_body
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[b].reshape(3, 3)
        T[:3, 3] = self.data.xpos[b]
        return T

    # ------------------------------------------------------------------ objects
    def object_poses(self) -> list[np.ndarray]:
        """(4, 4) float64 object -> world per object, scene order (removed ones far away)."""
        out = []
        for b in self.object_bodies:
            T = np.eye(4)
            T[:3, :3] = self.data.xmat[b].reshape(3, 3)
            T[:3, 3] = self.data.xpos[b]
            out.append(T)
        return out

    def lowest_points(self) -> np.ndarray:
        """(N,) m: the lowest z of each object's convex parts (height above the table top)."""
        out = np.empty(self.n_objects)
        for i, b in enumerate(self.object_bodies):
            R, t = self.data.xmat[b].reshape(3, 3), self.data.xpos[b]
            out[i] = float((self._obj_vertices[i] @ R[2] + t[2]).min())
        return out

    def hand_contacts(self) -> np.ndarray:
        """(N,) bool: the object touches the hand now."""
        d = self.data
        out = np.zeros(self.n_objects, bool)
        if d.ncon == 0:
            return out
        g1, g2 = d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon]
        for a, b in ((g1, g2), (g2, g1)):
            m = self.is_hand_geom[a] & (self.geom_object[b] >= 0)
            out[self.geom_object[b[m]]] = True
        return out

    def hand_world_penetration(self) -> float:
        """Deepest penetration (m, >= 0) between the hand and the table or an object."""
        d = self.data
        if d.ncon == 0:
            return 0.0
        g1, g2 = d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon]
        m = self.is_hand_geom[g1] != self.is_hand_geom[g2]
        return float(max(0.0, -d.contact.dist[: d.ncon][m].min())) if m.any() else 0.0

    def remove(self, i: int) -> None:
        """Take object i off the plate: collisionless, gravity compensated, far below the world."""
        m, d = self.model, self.data
        for g in self.object_geoms[i]:
            m.geom_contype[g] = 0
            m.geom_conaffinity[g] = 0
        m.body_gravcomp[self.object_bodies[i]] = 1.0
        a = self.object_qpos[i]
        d.qpos[a : a + 3] = (10.0 * (i + 1), 0.0, _REMOVED_Z)
        d.qpos[a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
        d.qvel[self.object_dof[i] : self.object_dof[i] + 6] = 0.0
        self.removed[i] = True
        mujoco.mj_forward(m, d)
        self._snapshot = self.get_state()

    def object_speeds(self) -> np.ndarray:
        """(N,) max of linear speed (m/s) and angular speed × 5 cm, per object."""
        v = np.empty(self.n_objects)
        for i, a in enumerate(self.object_dof):
            q = self.data.qvel[a : a + 6]
            v[i] = max(float(np.linalg.norm(q[:3])), 0.05 * float(np.linalg.norm(q[3:])))
        return v

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        mujoco.mj_step(self.model, self.data, nstep=int(n))

    def settle(self, max_time: float = 1.0, speed: float = 0.005, chunk: float = 0.02) -> float:
        """Step (hand parked) until every object moves slower than ``speed`` m/s (and rad/s ×
        5 cm) or ``max_time`` s passed. Returns the simulated time (s). Recovers the previous
        snapshot if the physics went unstable. The settled state becomes the recovery point."""
        self.park_hand()
        n = max(1, int(round(chunk / self.timestep)))
        t = 0.0
        while t < max_time:
            self.step(n)
            t += n * self.timestep
            if not self.healthy():
                self.recover()
                return t
            live = ~self.removed
            if not live.any() or self.object_speeds()[live].max() < speed:
                break
        self._snapshot = self.get_state()
        return t

    def sim_time(self) -> float:
        return float(self.data.time)
