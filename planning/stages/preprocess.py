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
        # what the frame hints read (planning.response): the cloud's z, the plane's pose
        ctx.count("camera_pose", pose is not None)
        if pose is None:  # a world-frame cloud sent as a camera-frame one lies at z <= 0
            behind = np.count_nonzero(scene.points[:, 2] <= 0) / max(len(scene.points), 1)
            ctx.count("behind_camera", round(float(behind), 3))
        if scene.plane is not None:
            ctx.count("plane_distance_m", round(abs(float(scene.plane[3])), 4))
            if scene.up is not None:
                up = np.asarray(scene.up, np.float64) / np.linalg.norm(scene.up)
                ctx.count("plane_up", round(float(np.dot(scene.plane[:3], up)), 3))
        check_units(ctx)
