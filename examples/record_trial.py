"""Plan on a sample over HTTP, "execute" the best grasp, and record its outcome as a trial.

python examples/record_trial.py [URL] [success|failure]. On a robot the outcome comes from the
hand (is an object still held after the lift?); here it is given on the command line. Trials
train the decision model (``multigrasp train --trials data/trials.sqlite``).
"""

from __future__ import annotations

import os
import sys

from multigrasp.client import GraspClient
from multigrasp.examples import sample

url = sys.argv[1] if len(sys.argv) > 1 else "http://127.0.0.1:8080"
success = (sys.argv[2] if len(sys.argv) > 2 else "success") == "success"
points, camera_pose = sample("household")

with GraspClient(url, token=os.environ.get("MULTIGRASP_API_TOKEN")) as client:
    grasps = client.plan(points, top_k=1, camera_pose=camera_pose)
    if not len(grasps):
        sys.exit("no grasp planned; nothing to record")
    best = grasps[0]
    # A client-made trial_id makes a retried post idempotent; the SDK picks one if omitted.
    receipt = client.record_trial(
        best, success=success, source="real", metadata={"object": "mug", "example": True}
    )
    print(f"trial {receipt.trial_id}: created {receipt.created}, {receipt.count} stored for "
          f"{receipt.hand}")
