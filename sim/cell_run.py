"""``multigrasp cell run --config sim``: clear simulated plates with ``GraspExecutor`` through
the running HTTP service, and summarise them with the keys of ``sim bench --json``.

The plates are those of ``sim bench`` (``clearing.make_plate``: the same seed gives the same
objects and placements), seen by the cell's fixed overhead camera instead of a random one. Each
attempt is one ``GraspExecutor.pick``: capture, plan over HTTP, the reachability and workspace
checks, the arm's motions with physics throughout (free-space moves included), judging from the
hand's feedback, the drop at the cell's drop pose, and ``record_trial``. The label stored is the
simulator's truth — the object the hand lifted is the one that landed in the bin — and the hand's
own verdict goes in the trial's metadata (``judged``), so the summary also reports how often the
feedback judge agrees with the truth.

A plate ends when it is empty or after ``MAX_FAILURES`` failed attempts in a row; a protective
stop clears itself (an operator's job on a real cell) and counts as a failed attempt.
"""

from __future__ import annotations

import time
import uuid
from collections import Counter
from typing import Any

import numpy as np

from multigrasp.client.robots.cell import CellConfig
from multigrasp.client.robots.errors import SafetyStopError
from multigrasp.client.robots.executor import GraspExecutor

from .bench import summarise
from .cell import SimCell, SimUnstable
from .clearing import MAX_FAILURES, Attempt, ObjectSource, Plate, make_plate, plate_seed

__all__ = ["run_sim_cell"]


def run_sim_cell(
    config: CellConfig,
    client: Any,
    objects: str = "builtin",
    plates: int = 5,
    seed: int = 0,
    *,
    max_failures: int = MAX_FAILURES,
    plan_options: dict | None = None,
    plate_policy: str = "none",
    dry_run: bool = False,
    log=None,
) -> dict:
    """Clear ``plates`` plates of run ``seed``; the summary dict (see the module docstring).
    ``plate_policy``: the executor's (``executor.PLATE_POLICIES``); its below-cut grasps count
    as ``fallback`` trials, its second looks as ``wider`` attempts, as ``sim bench`` counts
    them."""
    log = log or (lambda s: None)
    src = ObjectSource(objects)
    pool = src.load()
    cell = SimCell(config)
    hand = cell.hand_model
    state: dict = {}

    def truth(step: str):
        if step == "lifted":
            state["held"] = cell.held_object()
            return state["held"]
        fallen = cell.remove_fallen()
        state["fallen"] = fallen
        return state["held"] >= 0 and state["held"] in fallen

    ex = GraspExecutor(cell.as_cell(), client, dry_run=dry_run, source="sim", truth=truth, top_k=5,
                       plan_options={"num_seeds": 512, **(plan_options or {})},
                       plate_policy=plate_policy, run_id=f"s{seed}-{uuid.uuid4().hex[:6]}",
                       log=log)  # fmt: skip
    done: list[Plate] = []
    recorded: list[str] = []
    judged_ok = judged_n = 0
    t0 = time.perf_counter()
    for i in range(plates):
        scene_seed, scene = make_plate(seed, i, pool)
        cell.load(scene, seed=scene_seed)
        n = len(scene.objects)
        plate = Plate(i, scene_seed, n, [o.name for o in scene.objects],
                      [o.category for o in scene.objects], ranking="")  # fmt: skip
        failures, trials = 0, 0
        t_plate = time.perf_counter()
        for k in range(4 * n + max_failures):
            if (cell.world.removed.all()) or failures >= max_failures:
                break
            state.clear()
            ex.plan_options["seed"] = int(plate_seed(scene_seed, k) % (2**31))
            t_sim = cell.clock()
            try:
                res = ex.pick(label=f"p{i}-a{k}")
            except SafetyStopError as exc:  # recorded by the executor; clear it and go on
                log(f"plate {i} attempt {k}: {exc}")
                res = ex.last
                cell.arm.reset(config.arm.home.matrix4())  # clears the stop
            except SimUnstable as exc:
                log(f"plate {i} attempt {k}: {exc}")
                res = _stopped_result(exc, "unstable")
            labels = cell.camera.last_labels
            target = _target(res, labels, cell)
            if res.trial_id:
                recorded.append(res.trial_id)
            if res.judged is not None and "placed" in res.truth:
                judged_n += 1
                judged_ok += int(res.judged == bool(res.truth["placed"]))
            held = int(state.get("held", -1)) if res.success else -1
            att = Attempt(
                plate=i, attempt=k, trial=trials if res.executed else -1,
                executed=res.executed, success=res.success, reason=res.reason,
                fallback=res.below_cut, wider=res.looked_again, target=target, held=held,
                target_name=plate.names[target] if target >= 0 else "",
                target_category=plate.categories[target] if target >= 0 else "",
                score=float(res.grasp.score) if res.grasp is not None else 0.0,
                sim_time=cell.clock() - t_sim, plan_ms=res.plan_ms,
            )  # fmt: skip
            plate.attempts.append(att)
            trials += int(res.executed)
            if res.success:
                plate.picked += 1
                failures = 0
            else:
                failures += 1
            fell = [j for j in cell.remove_fallen() if j != held]
            plate.fell_off += len(fell)
            cell.arm.reset(config.arm.home.matrix4())
            cell.hand.set_actuators([1000] * 6)
            cell.settle(max_time=1.0)
            log(f"plate {i} attempt {k}: {res.reason}"
                f"{' (' + res.error[:80] + ')' if res.error else ''}")  # fmt: skip
        plate.wall_s = time.perf_counter() - t_plate
        done.append(plate)
        log(f"plate {i}: picked {plate.picked}/{n}")
    wall = time.perf_counter() - t0
    out = summarise(done, "cell", hand.name, seed, src, wall, 1)
    rankings = {getattr(client, "last_ranking", "")} - {""}
    out.update(
        cell=config.name,
        plate_policy=plate_policy,
        ranking=",".join(sorted(rankings)) or out["ranking"],
        recorded=len(recorded),
        trial_ids=recorded,
        judge_agreement=judged_ok / judged_n if judged_n else None,
        not_executed=dict(
            sorted(Counter(a.reason for p in done for a in p.attempts if not a.executed).items())
        ),  # fmt: skip
    )
    return out


def _stopped_result(exc: Exception, reason: str):
    from multigrasp.client.robots.executor import PickResult

    return PickResult(False, False, reason, error=str(exc))


def _target(res, labels: np.ndarray | None, cell: SimCell) -> int:
    """The scene index of the object the grasp aimed at (nearest labelled point to its centre)."""
    g = res.grasp
    if g is None or labels is None:
        return -1
    pts = cell.camera.last_points
    obj = labels >= 0
    if not obj.any():
        return -1
    c = np.asarray(g.grasp_pose.position, np.float64)
    d = np.linalg.norm(pts[obj] - c, axis=1)
    return int(labels[obj][int(np.argmin(d))])
