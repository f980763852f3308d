"""Stage ``contacts``: the contact width of each returned grasp, measured on the scene.

The representation keeps, per cell, the *opening* width: the symmetric opening centred on the
grasp point that clears both contacts, 2·max(e+, e-) + margin (``GraspArray.width``; the
hand's pre-shape opens to it). The contact width is e+ + e-: the distance between the two
contacts along the closing axis y, where e± are the extremes along ±y of the scene's voxel
points in the closing slab (x from the representation's ``x_min`` to the grasp depth,
|z| ≤ its ``finger_half_height``, |y| within half the opening). Only the returned grasps are
measured (top_k ball queries).
"""

from __future__ import annotations

import numpy as np

from multigrasp.planning.context import PlanContext
from multigrasp.planning.grasps import GraspArray
from multigrasp.planning.preprocess import SceneCloud


class ContactWidth:
    name = "contacts"

    def run(self, ctx: PlanContext) -> None:
        rep = ctx.representation
        g = ctx.grasps
        g.contact_width = contact_widths(ctx.scene, g, float(rep.x_min), rep.finger_half_height)


def contact_widths(
    scene: SceneCloud, grasps: GraspArray, x_min: float, half_height: float
) -> np.ndarray:
    """(K,) float32 m: distance between the two contacts along each grasp's closing axis.

    scene: its voxel points and KD-tree (cloud frame); grasps: rotation, translation, depth
    and opening ``width`` (cloud frame, m); x_min (m, ≤ 0): where the closing slab starts
    along the approach; half_height (m): the fingers' half-height across the closing plane.
    """
    K = len(grasps)
    out = np.zeros(K, np.float32)
    if K == 0:
        return out
    t = grasps.translation.astype(np.float64)
    half = 0.5 * grasps.width.astype(np.float64)
    depth = grasps.depth.astype(np.float64)
    reach = np.sqrt(np.maximum(abs(x_min), depth) ** 2 + half**2 + half_height**2) + 1e-6
    near = scene.tree.query_ball_point(t, reach)
    for k in range(K):
        local = (scene.points[np.asarray(near[k], np.int64)] - t[k]) @ grasps.rotation[k]
        x, y, z = local[:, 0], local[:, 1], local[:, 2]
        slab = (x >= x_min) & (x <= depth[k]) & (np.abs(z) <= half_height)
        slab &= np.abs(y) <= half[k]
        y = y[slab]
        out[k] = (max(float(y.max()), 0.0) - min(float(y.min()), 0.0)) if len(y) else 0.0
    return out
