"""Plan grasps on a shipped sample in-process (no server): python examples/plan_python.py [NAME]."""

from __future__ import annotations

import sys

from multigrasp import Planner, plan_response
from multigrasp.examples import sample

name = sys.argv[1] if len(sys.argv) > 1 else "tabletop"
points, camera_pose = sample(name)  # (N,3) m, camera frame; (4,4) camera→world

planner = Planner()  # loads the representation, the hands and the shipped decision model once
result = planner.plan(
    points,
    camera_pose=camera_pose,  # gravity and the workspace's frame
    workspace={"min": [-0.3, -0.3, -0.02], "max": [0.3, 0.3, 0.4]},  # world frame, m
    top_k=5,
)
g = result.grasps  # array-backed: score (K,), rotation (K,3,3), translation (K,3), wrist (K,4,4)
print(f"{len(g)} grasps in {result.timing_ms['total']:.0f} ms")
body = plan_response(result)  # the JSON body of the HTTP API
for grasp in body["grasps"]:
    approach = [row[0] for row in grasp["grasp_pose"]["rotation"]]  # x axis = approach
    print(
        grasp["rank"],
        grasp["grasp_type"],
        f"score {grasp['score']:.3f}",
        "at",
        [round(v, 3) for v in grasp["grasp_pose"]["position"]],
        "approach",
        [round(v, 2) for v in approach],
    )
