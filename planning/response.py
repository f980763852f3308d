"""The response body of docs/design.md §9, built from a PlanResult; the CLI's --json and the
HTTP API both emit exactly this.

Every pose carries its ``frame`` ("camera": the cloud's; "world": through ``camera_pose``) and
is ``{frame, position [x,y,z] m, rotation 3×3 (columns = the frame's axes), quaternion
[x, y, z, w]}``. ``diagnostics`` explains the answer from the counts the stages recorded
(``PlanResult.counts``): never empty when no grasp came back.
"""

from __future__ import annotations

import math

import numpy as np

from multigrasp.planning.collision import posed_primitives
from multigrasp.planning.grasps import pose_dict
from multigrasp.planning.pipeline import PlanResult
from multigrasp.planning.units import HINT_EXTENT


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
    """Grasp k's posed collision primitives in the response's frame, as the collision check
    uses them: capsules {a, b, radius} and boxes {center, rotation, half_extents}."""
    out: list[dict] = []
    for a, b, r in zip(prim["cap_a"][k], prim["cap_b"][k], prim["cap_r"], strict=True):
        out.append({"type": "capsule", "a": _round(a), "b": _round(b), "radius": float(r)})
    for c, R, h in zip(prim["box_c"][k], prim["box_R"][k], prim["box_h"], strict=True):
        out.append(
            {"type": "box", "center": _round(c), "rotation": _round(R), "half_extents": _round(h)}
        )
    return out


def _pose(T: np.ndarray, frame: str) -> dict:
    return {"frame": frame, **pose_dict(T)}


def grasp_dict(
    hand, g, k: int, prim: dict[str, np.ndarray] | None = None, frame: str = "camera"
) -> dict:
    """Row k of a GraspArray ``g`` as the API's grasp object (rank k + 1), its poses in
    ``frame`` (the frame g is in); ``prim``: the rows' posed collision primitives, to include
    as ``geometry``. Plans and tracks share it."""
    R, t = g.rotation[k], g.translation[k]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    opening = float(g.width[k])
    contact = float(g.contact_width[k])
    item = {
        "rank": k + 1,
        "score": round(float(g.score[k]), 6),
        "antipodal_score": round(float(g.antipodal_score[k]), 6),
        "grasp_type": hand.grasp_types[int(g.type_index[k])].name,
        "grasp_type_index": int(g.type_index[k]),
        "angle_index": int(g.angle_index[k]),
        "depth_index": int(g.depth_index[k]),
        "width": round(contact if math.isfinite(contact) else opening, 6),
        "opening_width": round(opening, 6),
        "depth": round(float(g.depth[k]), 6),
        "grasp_pose": _pose(T, frame),
        "hand_pose": _pose(g.wrist[k], frame),
        "pregrasp_hand_pose": _pose(g.pregrasp[k], frame),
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
    """The JSON-ready body: request_id, hand, frame, grasps, fallback_grasps (empty unless the
    request asked for them), look_again (null unless the answer is empty and the image border
    cuts an object), diagnostics, timing_ms, models."""
    g, hand, frame = result.grasps, result.hand, result.frame
    prim = posed_primitives(hand, g.q_preshape, g.wrist) if include_geometry and len(g) else None
    grasps = [grasp_dict(hand, g, k, prim, frame) for k in range(len(g))]
    fb = result.fallback
    some = fb is not None and len(fb) > 0
    fprim = posed_primitives(hand, fb.q_preshape, fb.wrist) if include_geometry and some else None
    fallback = [
        {**grasp_dict(hand, fb, k, fprim, frame), "below_cut": True}
        for k in range(len(fb) if fb is not None else 0)
    ]
    return {
        "request_id": result.request_id,
        "hand": hand.name,
        "frame": frame,
        "grasps": grasps,
        "fallback_grasps": fallback,
        "look_again": _look_again(result),
        "diagnostics": diagnostics(result),
        "timing_ms": {k: round(v, 3) for k, v in result.timing_ms.items()},
        "models": result.models,
    }


def _look_again(result: PlanResult) -> dict | None:
    """``{frame, position, cut_points}``: where a second view should look, or None."""
    if result.look_again is None:
        return None
    return {
        "frame": result.frame,
        "position": np.round(np.asarray(result.look_again, np.float64), 6).tolist(),
        "cut_points": int(result.counts.get("border_cut_points", 0)),
    }


# ----------------------------------------------------------------------------- diagnostics
def _d(code: str, message: str, count: int | float | None = None) -> dict:
    out: dict = {"code": code, "message": message}
    if count is not None:
        out["count"] = count
    return out


def diagnostics(result: PlanResult) -> list[dict]:
    """``[{code, message, count?}]``: deprecation notes and frame/unit hints always; for an
    empty answer also why (``no_grasp`` first), then the counts stage by stage."""
    c = result.counts
    out = [_d("deprecated_option", note) for note in result.notes]
    out += hints(c)
    if len(result.grasps):
        return out
    return [_d("no_grasp", "no grasp came back: " + _reason(result)), *_funnel(result), *out]


def hints(c: dict) -> list[dict]:
    """Hints that the cloud is in the wrong unit or frame (from the preprocess counts)."""
    out = []
    extent = c.get("extent_m")
    if extent is not None and extent > HINT_EXTENT:
        out.append(_d("cloud_extent", f"the kept points span {extent:.1f} m, where a work "
                      "cell's cloud spans about a metre: is the cloud in centimetres, or a "
                      "workspace missing?", extent))  # fmt: skip
    if not c.get("camera_pose", True):
        behind = c.get("behind_camera", 0.0)
        if behind > 0.5:
            out.append(_d("behind_camera", f"{100 * behind:.0f} % of the points lie behind "
                          "the camera (z ≤ 0): the cloud looks like it is in a world frame; "
                          "send the camera-frame cloud with camera_pose", behind))  # fmt: skip
        dist = c.get("plane_distance_m")
        if dist is not None and dist < 0.05:
            out.append(_d("plane_at_origin", f"the support plane passes {100 * dist:.1f} cm "
                          "from the cloud's origin, where the camera should be: the cloud "
                          "looks like it is in a world frame; send the camera-frame cloud "
                          "with camera_pose", dist))  # fmt: skip
    up = c.get("plane_up")
    if up is not None and up < -0.5:
        out.append(_d("plane_faces_away", "the support plane's top faces away from the "
                      "camera in the world that camera_pose gives (the camera would be under "
                      "the table): is camera_pose world→camera instead of camera→world?",
                      up))  # fmt: skip
    return out


def _funnel(result: PlanResult) -> list[dict]:
    """The counts behind an empty answer, in pipeline order, in plain words."""
    c, opts = result.counts, result.options
    out = []
    if "points_kept" in c:
        where = " inside the workspace" if c.get("workspace") else ""
        out.append(_d("points_kept", f"{c['points_kept']} of {c['points_received']} points "
                      f"kept{where}", c["points_kept"]))  # fmt: skip
    if "plane_found" in c:
        if c["plane_found"]:
            msg = f"support plane found ({c['plane_voxels']} of {c['voxels']} voxels on it)"
        else:
            msg = "no support plane found: nothing is taken for the table"
        out.append(_d("support_plane", msg, c.get("plane_voxels", 0)))
    rows = [
        ("seeds", "grasp points sampled on object surfaces (off the support plane)"),
        (
            "cut_pruned_seeds",
            "of them were not represented: their lever-arm weight alone keeps every cell "
            f"below the confidence cut (min_score {_cut(result)})",
        ),
        (
            "seeds_feasible",
            "of them have a parallel grasp the hand can close (contacts on both "
            "sides, within its width)",
        ),
        (
            "seeds_in_cone",
            "of them can be approached within the approach cone (from above, or "
            "along the camera's view without a camera pose)",
        ),
        (
            "floor_removed_seeds",
            "lost every cell to the antipodal floor (min_antipodal "
            f"{opts.min_antipodal if opts else ''})",
        ),
        (
            "seeds_scored",
            "grasp points have a cell the hand can pre-shape and the ranking scores above 0",
        ),
        (
            "cut_removed_seeds",
            "of them lost every cell to the confidence cut (min_score "
            f"{c.get('min_score', '')}): the ranking predicts failure there; "
            "lower min_score to see them",
        ),
        ("candidates", "candidate grasps went to the collision check"),
        ("second_pass_candidates", "more candidates from the seeds' next cells (second pass)"),
        ("collision_removed", "collided with the scene in their final pose"),
        ("unseen_space_removed", "reached into space the camera never observed"),
        ("corridor_removed", "collided on their approach"),
        ("suppressed", "were suppressed as near-duplicates of better grasps"),
        ("contact_check_removed", "failed the contact check on the raw points"),
        ("verification_removed", "failed the exact collision check"),
        ("fallback_grasps", "collision-free grasps from below the cut are in fallback_grasps"),
        (
            "border_cut_points",
            "object points lie on the image border, which cuts an object there: a camera that "
            "can move sees it whole from a view centred on look_again",
        ),
    ]
    for key, words in rows:
        if key in c:
            out.append(_d(key, f"{c[key]} {words}", c[key]))
    return out


def _cut(result: PlanResult) -> str:
    """The confidence cut in force, as the diagnostics print it."""
    return str(result.counts.get("min_score", ""))


def empty_stage(counts: dict) -> str:
    """The stage whose survivors ran out, from a plan's ``counts``: ``surface`` (no grasp point
    off the support plane), ``width`` (no parallel grasp the hand can close), ``cut`` (the
    confidence cut refused every cell, before or after representing them), ``cone`` (none
    approachable within the cone), ``floor`` (every cell below the pre-shape table or the
    antipodal floor), ``pose`` (no candidate could be posed), ``collision`` (every candidate
    was refused by the collision and verification checks, or suppressed)."""
    if counts.get("seeds", 1) == 0:
        return "surface"
    if counts.get("seeds_feasible", 1) == 0:
        return "cut" if counts.get("cut_pruned_seeds", 0) > 0 else "width"
    if counts.get("seeds_in_cone", 1) == 0:
        return "cone"
    scored = counts.get("seeds_scored", 1)
    if scored == 0:
        return "floor"
    if scored - counts.get("cut_removed_seeds", 0) <= 0:
        return "cut"
    if counts.get("candidates", 1) == 0:
        return "pose"
    return "collision"


_EMPTY_REASONS = {
    "surface": "no object surface to grasp (every point is on the support plane or cropped)",
    "width": "no grasp point has a parallel grasp the hand can close",
    "cone": "no grasp point can be approached within the approach cone",
    "floor": "no cell passed the hand's pre-shape table and the ranking's floor",
    "pose": "no candidate grasp could be posed",
    "collision": "every candidate was refused by the collision and verification checks",
}


def _reason(result: PlanResult) -> str:
    """The first stage whose survivors ran out, in words."""
    stage = empty_stage(result.counts)
    if stage == "cut":
        return f"the confidence cut (min_score {_cut(result)}) refused every cell"
    if stage == "collision" and result.options is not None and not result.options.collision_check:
        return "every candidate was suppressed"
    return _EMPTY_REASONS[stage]
