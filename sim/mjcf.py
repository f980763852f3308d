"""MJCF of a hand, generated from its profile (docs/design.md §6, §11): one source of truth.

The hand is one free-floating body tree rooted at the **wrist frame** (origin at the flange face,
+z toward the fingertips, +x the palm normal). Every profile link becomes a body with the very
capsules and boxes the planner's collision geometry uses (``Hand.capsules`` / ``Hand.boxes``),
every joint a hinge or slide with the profile's axis and limits, every coupling (``mimic``) a
joint equality constraint ``q = offset + multiplier * q_src`` (polycoef).

The arm is not modelled: a **floating wrist** (free joint) is pulled toward a mocap target body
by six Cartesian position actuators (site transmission with ``refsite``, three translational, three
rotational) whose forces are clipped, so the wrist tracks the target like a force-limited arm in
impedance mode: a blocked approach stays blocked instead of teleporting through the obstacle.
The trial moves the target with bounded speed. Gravity on the hand is compensated (the arm
carries it), so the wrist holds its pose without sag.

Finger actuators are position servos on the actuated joints, torque-limited so that the finger's
contact point pushes with at most the profile's ``max_force`` (N), by virtual work: torque limit =
max_force × |d contact / d q| (m per rad, couplings included). Their speed limit
(``max_speed``) is enforced by ramping the servo targets (see ``sim.trial``).

Names: every element is prefixed (default ``"hand/"``): bodies ``<p><link>``, joints
``<p><joint>``, finger actuators ``<p><actuator>``, the wrist body ``<p>wrist_body`` with its free
joint ``<p>free`` and site ``<p>wrist_site``, the target mocap ``<p>target`` with site
``<p>target_site``, arm actuators ``<p>arm_x .. <p>arm_rz``.

Collision classes: hand geoms have contype 2 / conaffinity 1, world geoms contype 1 / conaffinity
3, so the hand collides with the world but not with itself (the profile's primitives overlap at
the joints by design, and the real hand's links cannot interpenetrate anyway).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from multigrasp.hands import kinematics as kin
from multigrasp.hands.hand import Hand

__all__ = [
    "ARM_FORCE",
    "ARM_KP",
    "ARM_KP_ROT",
    "ARM_TORQUE",
    "HAND_CONAFFINITY",
    "HAND_CONTYPE",
    "HandMJCF",
    "PAD_FRICTION",
    "TIMESTEP",
    "WORLD_CONAFFINITY",
    "WORLD_CONTYPE",
    "finger_torque_limits",
    "hand_fragments",
    "hand_mjcf",
]

#: physics step (s): 4 ms keeps the force-limited servos and 12-object piles stable (implicit
#: damping, elliptic cones, no-slip) at half the cost of 2 ms
TIMESTEP = 0.004
HAND_CONTYPE, HAND_CONAFFINITY = 2, 1
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 3
#: sliding, torsional (m), rolling (m) friction of the finger pads (rubber)
PAD_FRICTION = (1.0, 0.005, 0.0001)
#: arm (wrist) servo: stiffness N/m and N·m/rad; force limit N, torque limit N·m (UR5-class arm
#: in a force-limited mode: holds a 5 kg payload, cannot crush through a table-top object)
ARM_KP, ARM_FORCE = 3000.0, 100.0
ARM_KP_ROT, ARM_TORQUE = 60.0, 10.0
#: finger servo: the torque limit is reached at this posture error (rad or m), so a target
#: ``closing_overlap`` past contact squeezes with the full force
_SATURATION_ERROR = 0.03
_ARMATURE = 0.002  # kg·m² (kg for slides): reflected motor inertia of the geared finger drives
_MIN_MASS = 1e-3  # kg: MuJoCo needs positive body mass


@dataclass(frozen=True)
class HandMJCF:
    """XML fragments of one hand for composition into a larger model (strings, MJCF)."""

    body: str  # the target mocap body and the wrist body tree, for <worldbody>
    actuators: str  # for <actuator>
    equalities: str  # for <equality>
    prefix: str


def _f(x) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(x))


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, np.float64).ravel())
    return q


def _link_volume(hand: Hand, li: int) -> float:
    """Volume (m³) of link li's primitives (overlaps counted twice: only used to spread mass)."""
    v = 0.0
    for k in np.flatnonzero(hand._cap_link == li):
        r = hand._cap_r[k]
        v += math.pi * r * r * float(np.linalg.norm(hand._cap_b[k] - hand._cap_a[k]))
        v += 4.0 / 3.0 * math.pi * r**3
    for k in np.flatnonzero(hand._box_link == li):
        v += 8.0 * float(np.prod(hand._box_h[k]))
    return v


def _geoms(hand: Hand, li: int, prefix: str) -> list[str]:
    """<geom> lines of link li in its own frame; density spreads the link's mass over them."""
    link = hand.profile.links[li]
    vol = _link_volume(hand, li)
    rho = max(link.mass, _MIN_MASS) / vol if vol > 0 else 1000.0
    common = (
        f'contype="{HAND_CONTYPE}" conaffinity="{HAND_CONAFFINITY}" condim="4" '
        f'friction="{_f(PAD_FRICTION)}" density="{rho:.9g}"'
    )
    out = []
    for n, k in enumerate(np.flatnonzero(hand._cap_link == li)):
        a, b = hand._cap_a[k], hand._cap_b[k]
        out.append(
            f'<geom name="{prefix}{link.name}_c{n}" type="capsule" fromto="{_f(a)} {_f(b)}" '
            f'size="{hand._cap_r[k]:.9g}" {common}/>'
        )
    for n, k in enumerate(np.flatnonzero(hand._box_link == li)):
        out.append(
            f'<geom name="{prefix}{link.name}_b{n}" type="box" pos="{_f(hand._box_c[k])}" '
            f'quat="{_f(_quat(hand._box_R[k]))}" size="{_f(hand._box_h[k])}" {common}/>'
        )
    if not out:  # a link without geometry still needs mass
        out.append(f'<inertial pos="0 0 0" mass="{max(link.mass, _MIN_MASS):.9g}" '
                   'diaginertia="1e-7 1e-7 1e-7"/>')  # fmt: skip
    return out


def finger_torque_limits(hand: Hand) -> np.ndarray:
    """(n_act,) torque (N·m) or force (N, prismatic) limit of each actuator, device order.

    By virtual work every finger the actuator moves (through couplings too: both jaws of a
    parallel gripper) then pushes with at most ``max_force`` N at its fingertip contact (wrap 0):
    limit = max_force × Σ_fingers |d p_contact / d q_act|, the derivative taken at the middle of
    the joint ranges.
    """
    ch, p = hand.chain, hand.profile
    li = {n: i for i, n in enumerate(hand.link_names)}
    out = np.empty(len(p.actuators))
    h = 1e-4
    for a_i, act in enumerate(p.actuators):
        j = hand.joint_names.index(act.joint)
        q = 0.5 * (ch.lower + ch.upper)[None].repeat(2, 0)
        q[0, j] -= h
        q[1, j] += h
        T = kin.forward_kinematics(ch, q)
        lever = 0.0
        for f in p.fingers:
            c = f.contacts[0]
            Tl = T[:, li[c.link]]
            pts = Tl[:, :3, :3] @ np.asarray(c.point) + Tl[:, :3, 3]
            lever += float(np.linalg.norm(pts[1] - pts[0]) / (2 * h))
        out[a_i] = act.max_force * max(lever, 1e-3)
    return out


def hand_fragments(hand: Hand, prefix: str = "hand/") -> HandMJCF:
    """The hand's MJCF fragments (see the module docstring for names and frames).

    The wrist body starts at the world origin; place it (and the target) through ``qpos`` and
    ``mocap_pos`` / ``mocap_quat`` at run time.
    """
    ch, p = hand.chain, hand.profile
    L = len(hand.link_names)
    children: dict[int, list[int]] = {i: [] for i in range(-1, L)}
    for i in ch.order:
        children[int(ch.parent[i])].append(i)
    joints = {j.name: j for j in p.joints}

    def body(i: int, depth: int) -> list[str]:
        pad = "  " * depth
        j = int(ch.joint[i])
        name = hand.link_names[i]
        T = ch.origin[i]
        lines = [
            f'{pad}<body name="{prefix}{name}" pos="{_f(T[:3, 3])}" quat="{_f(_quat(T[:3, :3]))}" '
            'gravcomp="1">'
        ]
        jn = hand.joint_names[j]
        spec = joints[jn]
        lo, hi = float(ch.lower[j]), float(ch.upper[j])
        if spec.mimic is not None:
            # Widen a coupled joint's range to the coupling's image of its source's range so
            # the equality never fights the limit (the Hand clips instead; the two differ only
            # where the coupling leaves the range, e.g. <= 0.045 rad at an open Inspire finger).
            s = hand.joint_names.index(spec.mimic.joint)
            img = spec.mimic.multiplier * np.array([ch.lower[s], ch.upper[s]]) + spec.mimic.offset
            lo, hi = min(lo, float(img.min())), max(hi, float(img.max()))
        kind = "slide" if ch.prismatic[i] else "hinge"
        lines.append(
            f'{pad}  <joint name="{prefix}{jn}" type="{kind}" axis="{_f(ch.axis[i])}" '
            f'range="{lo:.9g} {hi:.9g}" limited="true" armature="{_ARMATURE}" damping="0.01"/>'
        )
        lines += [f"{pad}  {g}" for g in _geoms(hand, i, prefix)]
        for c in children[i]:
            lines += body(c, depth + 1)
        lines.append(f"{pad}</body>")
        return lines

    wb = [
        f'<body name="{prefix}target" mocap="true" pos="0 0 0">',
        f'  <site name="{prefix}target_site" size="0.005" rgba="0 1 0 0.3"/>',
        "</body>",
        f'<body name="{prefix}wrist_body" pos="0 0 0" gravcomp="1">',
        f'  <freejoint name="{prefix}free"/>',
        f'  <site name="{prefix}wrist_site" size="0.005"/>',
    ]
    for i in children[-1]:  # links fixed to the wrist frame: their geoms sit on the wrist body
        wb += ["  " + g for g in _geoms(hand, i, prefix)]
    for i in children[-1]:
        for c in children[i]:
            wb += body(c, 1)
    wb.append("</body>")

    limits = finger_torque_limits(hand)
    acts = []
    for a_i, act in enumerate(p.actuators):
        j = hand.joint_names.index(act.joint)
        kp = limits[a_i] / _SATURATION_ERROR
        kv = 2.0 * math.sqrt(kp * _ARMATURE)  # about critically damped on the armature alone
        acts.append(
            f'<position name="{prefix}{act.name}" joint="{prefix}{act.joint}" kp="{kp:.9g}" '
            f'kv="{kv:.9g}" forcelimited="true" forcerange="{-limits[a_i]:.9g} {limits[a_i]:.9g}" '
            f'ctrllimited="true" ctrlrange="{ch.lower[j]:.9g} {ch.upper[j]:.9g}"/>'
        )
    m_hand = max(sum(ln.mass for ln in p.links), p.mass)
    kv_t = 2.0 * math.sqrt(ARM_KP * m_hand)
    kv_r = 2.0 * math.sqrt(ARM_KP_ROT * m_hand * 0.05**2)  # inertia ~ m (5 cm)²
    for k, ax in enumerate(("x", "y", "z", "rx", "ry", "rz")):
        gear = np.zeros(6)
        gear[k] = 1.0
        kp, kv, fl = (ARM_KP, kv_t, ARM_FORCE) if k < 3 else (ARM_KP_ROT, kv_r, ARM_TORQUE)
        acts.append(
            f'<position name="{prefix}arm_{ax}" site="{prefix}wrist_site" '
            f'refsite="{prefix}target_site" gear="{_f(gear)}" kp="{kp:.9g}" kv="{kv:.9g}" '
            f'forcelimited="true" forcerange="{-fl:.9g} {fl:.9g}" ctrllimited="false"/>'
        )
    eqs = []
    for jn, spec in joints.items():
        if spec.mimic is not None:
            m = spec.mimic
            eqs.append(
                f'<joint name="{prefix}couple_{jn}" joint1="{prefix}{jn}" '
                f'joint2="{prefix}{m.joint}" polycoef="{m.offset:.9g} {m.multiplier:.9g} 0 0 0" '
                'solref="0.004 1"/>'
            )
    return HandMJCF("\n".join(wb), "\n".join(acts), "\n".join(eqs), prefix)


def option_xml(timestep: float = TIMESTEP) -> str:
    """The <option> shared by every model here: small step, elliptic cones, no-slip passes (the
    fingers otherwise creep on a held object), implicit damping for the stiff servos."""
    return (
        '<compiler angle="radian" autolimits="true"/>\n  '
        f'<option timestep="{timestep:.9g}" gravity="0 0 -9.81" cone="elliptic" '
        'impratio="10" noslip_iterations="3" integrator="implicitfast" iterations="50" '
        'tolerance="1e-8"/>'
    )


def hand_mjcf(hand: Hand, prefix: str = "hand/", timestep: float = TIMESTEP) -> str:
    """A standalone MJCF model (XML text) of the hand alone: the floating wrist, its target, the
    finger servos and couplings, gravity compensated. ``SimWorld`` composes the same fragments
    with a table and objects."""
    return model_xml(hand.name, hand_fragments(hand, prefix), timestep)


def model_xml(name: str, hand: HandMJCF, timestep: float, head: str = "", world: str = "") -> str:
    """The MJCF document around a hand's fragments: options, optional `head` elements (size,
    assets), optional `world` bodies before the hand, then its actuators and couplings."""
    return f"""<mujoco model="{name}">
  {option_xml(timestep)}
{head}
  <worldbody>
{world}
{hand.body}
  </worldbody>
  <actuator>
{hand.actuators}
  </actuator>
  <equality>
{hand.equalities}
  </equality>
</mujoco>
"""
