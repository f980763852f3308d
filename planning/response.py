"""The response body of DESIGN §9, built from a PlanResult; the CLI's --json and the HTTP API
both emit exactly this."""

from __future__ import annotations

import numpy as np

from multigrasp.planning.collision import posed_primitives
from multigrasp.planning.grasps import pose_dict
from multigrasp.planning.planner import PlanResult


def _round(x, nd: int = 6):
    return np.round(np.asarray(x, np.float64), nd).tolist()


def posture_dict(hand, q: np.ndarray) -> dict:
    """One posture: radians by joint name and the device's actuator units by actuator name."""
    units = hand.joints_to_actuators(q[None])[0]
    return {
        "joints": {n: round(float(v), 6) for n, v in zip(hand.joint_names, q, strict=True)},
        "actuators": {
            n: round(float(v), 2) for n, v in zip(hand.actuator_names, units, strict=True)
        },
    }


def geometry_list(prim: dict[str, np.ndarray], k: int) -> list[dict]:
    """Grasp k's posed collision primitives in the cloud frame, as the collision check uses
    them: capsules {a, b, radius} and boxes {center, rotation, half_extents}."""
    out: list[dict] = []
    for a, b, r in zip(prim["cap_a"][k], prim["cap_b"][k], prim["cap_r"], strict=True):
        out.append({"type": "capsule", "a": _round(a), "b": _round(b), "radius": float(r)})
    for c, R, h in zip(prim["box_c"][k], prim["box_R"][k], prim["box_h"], strict=True):
        out.append(
            {"type": "box", "center": _round(c), "rotation": _round(R), "half_extents": _round(h)}
        )
    return out


def grasp_dict(hand, g, k: int, prim: dict[str, np.ndarray] | None = None) -> dict:
    """Row k of a GraspArray ``g`` as the API's grasp object (rank k + 1), in g's frame;
    ``prim``: the rows' posed collision primitives, to include as ``geometry``."""
    R, t = g.rotation[k], g.translation[k]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    item = {
        "rank": k + 1,
        "score": round(float(g.score[k]), 6),
        "antipodal_score": round(float(g.antipodal_score[k]), 6),
        "grasp_type": hand.grasp_types[int(g.type_index[k])].name,
        "grasp_type_index": int(g.type_index[k]),
        "angle_index": int(g.angle_index[k]),
        "depth_index": int(g.depth_index[k]),
        "width": round(float(g.width[k]), 6),
        "depth": round(float(g.depth[k]), 6),
        "grasp_pose": pose_dict(T),
        "hand_pose": pose_dict(g.wrist[k]),
        "pregrasp_hand_pose": pose_dict(g.pregrasp[k]),
        "posture": {
            "preshape": posture_dict(hand, g.q_preshape[k]),
            "grasp": posture_dict(hand, g.q_grasp[k]),
        },
        "collision_free": bool(g.collision_free[k]),
        "representation": np.round(g.features[k].astype(np.float64), 4).tolist(),
    }
    if prim is not None:
        item["geometry"] = geometry_list(prim, k)
    return item


def plan_response(result: PlanResult, include_geometry: bool = False) -> dict:
    """The JSON-ready body: request_id, hand, grasps, timing_ms, models."""
    g, hand = result.grasps, result.hand
    prim = posed_primitives(hand, g.q_preshape, g.wrist) if include_geometry and len(g) else None
    grasps = [grasp_dict(hand, g, k, prim) for k in range(len(g))]
    return {
        "request_id": result.request_id,
        "hand": hand.name,
        "grasps": grasps,
        "timing_ms": {k: round(v, 3) for k, v in result.timing_ms.items()},
        "models": result.models,
    }
