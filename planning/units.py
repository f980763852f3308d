"""The unit rule: a cloud that is surely not in metres is refused (docs/pipeline.md, "Units").

Applied to the scene after the workspace crop (so stray far points a crop removes do not
count). A depth camera's cloud of a work cell spans at most a few metres, and its 5 mm voxels
lie a voxel apart. A cloud in centimetres spans tens to hundreds of "metres" with its points
centimetres apart: the rule refuses a cloud whose largest bounding-box side exceeds
``MAX_EXTENT`` *and* whose median nearest-neighbour spacing (over the voxel points) exceeds
``MAX_SPACING``; both must hold, so a sparse metric cloud or one far-away cluster passes. A
cloud in millimetres already exceeds the validator's 100 m bound (``preprocess.validate_cloud``).
Clouds that are merely suspicious get a hint in the response's diagnostics instead
(``planning.response``).
"""

from __future__ import annotations

import numpy as np

from multigrasp.errors import CloudUnitsError
from multigrasp.planning.context import PlanContext

#: Largest bounding-box side (m) of a real cell's cloud: beyond it, not metres (with spacing).
MAX_EXTENT = 20.0
#: Median voxel nearest-neighbour spacing (m) beyond which the cloud is not metric (with extent).
MAX_SPACING = 0.05
#: Extent (m) above which an empty answer hints at the unit or a missing workspace.
HINT_EXTENT = 3.0
#: Voxel points sampled for the spacing.
SAMPLE = 500


def extent_and_spacing(points: np.ndarray, tree) -> tuple[float, float]:
    """(largest bounding-box side, median nearest-neighbour distance) of points (N,3) m,
    ``tree`` a cKDTree over them; the spacing from an evenly strided sample."""
    if len(points) < 2:
        return 0.0, 0.0
    lo, hi = getattr(tree, "mins", None), getattr(tree, "maxes", None)  # cKDTree keeps them
    if lo is None or hi is None:
        lo, hi = points.min(axis=0), points.max(axis=0)
    extent = float(np.max(np.asarray(hi) - np.asarray(lo)))
    sample = points[:: max(1, len(points) // SAMPLE)]
    d, _ = tree.query(sample, k=2)
    return extent, float(np.median(d[:, 1]))


def check_units(ctx: PlanContext) -> None:
    """Record the scene's extent and spacing; raise CloudUnitsError when surely not metres."""
    scene = ctx.scene
    extent, spacing = extent_and_spacing(scene.points, scene.tree)
    ctx.count("extent_m", round(extent, 3))
    ctx.count("spacing_m", round(spacing, 5))
    if extent > MAX_EXTENT and spacing > MAX_SPACING:
        guess = "millimetres" if extent > 1000 * MAX_EXTENT / 10 else "centimetres"
        raise CloudUnitsError(
            f"the cloud spans {extent:.0f} m with its points {spacing:.2f} m apart (median): "
            f"no depth camera sees that, so it looks like {guess}, not metres; scale it "
            f"(× 0.01 for cm, × 0.001 for mm) before sending"
        )
