"""Plan grasps on a shipped sample over HTTP with the SDK.

Start the service first (``make serve``), then: python examples/plan_http.py [URL] [NAME].
Set MULTIGRASP_API_TOKEN when the server requires a token.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from multigrasp.client import GraspClient
from multigrasp.examples import sample

url = sys.argv[1] if len(sys.argv) > 1 else "http://127.0.0.1:8080"
name = sys.argv[2] if len(sys.argv) > 2 else "tabletop"
points, camera_pose = sample(name)

with GraspClient(url, token=os.environ.get("MULTIGRASP_API_TOKEN")) as client:
    grasps = client.plan(
        points,
        hand="inspire",
        top_k=5,
        camera_pose=camera_pose,
        workspace=([-0.3, -0.3, -0.02], [0.3, 0.3, 0.4]),  # world frame (camera_pose given)
    )
    print(f"{len(grasps)} grasps, ranking {grasps.models['ranking']}")
    for g in grasps:
        wrist = np.round(g.hand_pose.position, 3)  # the flange, camera frame (m)
        print(g.rank, g.grasp_type, f"score {g.score:.3f}", "wrist at", wrist)
    if len(grasps):
        best = grasps[0]
        print("wrist pose (4×4, camera frame):")
        print(best.hand_pose.matrix().round(3))
        print("pre-shape, device units:", best.posture.preshape.actuators)
