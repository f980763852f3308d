"""Stage ``preprocess``: the raw cloud → the scene (crop, 5 mm voxels, normals to the camera,
support plane), then the unit rule (``planning.units``)."""

from __future__ import annotations

import numpy as np

from multigrasp.planning.context import PlanContext
from multigrasp.planning.preprocess import Workspace, preprocess
from multigrasp.planning.units import check_units


class Preprocess:
    name = "preprocess"

    def run(self, ctx: PlanContext) -> None:
        opts = ctx.options
        workspace = opts.workspace
        if workspace is not None:
            workspace = Workspace.from_bounds(workspace.min, workspace.max)
        pose = None if opts.camera_pose is None else np.asarray(opts.camera_pose, np.float64)
        ctx.count("points_received", int(len(ctx.points)))
        scene = preprocess(ctx.points, camera_pose=pose, workspace=workspace, rng=ctx.rng)
        ctx.scene = scene
        ctx.count("points_kept", int(len(scene.raw_points)))
        ctx.count("workspace", workspace is not None)
        ctx.count("voxels", int(len(scene.points)))
        ctx.count("plane_found", scene.plane is not None)
        ctx.count("plane_voxels", int(scene.on_plane.sum()))
        check_units(ctx)
