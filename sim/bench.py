"""Closed-loop benchmark (``multigrasp sim bench``): clear N plates with one policy and report
success per category, picks per hour and planning time.

Picks per hour are counted on the **robot's** clock: the simulated time of every executed trial
(approach, close, lift 0.2 m, 1 s shaken hold) plus a fixed ``GAP_S`` = 2.24 s per executed
attempt for what the simulator does not move — the arm's free-space motion to the pre-grasp and
the place motion (the paper's grasp-and-place overhead). Planning runs while the arm places the
previous object, so it is reported separately (``plan_ms_median``) and not added; attempts where
the planner returned no grasp cost no robot time. Settling between trials is a simulation
artefact and is not counted either.

A trial's category is that of the object the grasp aimed at (the label of the cloud point
nearest the grasp centre), so failures and successes are counted on the same basis.
"""

from __future__ import annotations

import json
import time
from collections import Counter, deque
from dataclasses import replace
from pathlib import Path

import numpy as np

from .clearing import POLICIES, ObjectSource, Plate, PlateRunner

__all__ = ["GAP_S", "bench", "format_report"]

GAP_S = 2.24  # s of unsimulated arm motion per executed attempt (the paper's grasp-and-place)


def bench(
    policy: str,
    scenes: int = 10,
    seed: int = 0,
    objects: str = "builtin",
    workers: int = 2,
    progress: bool = False,
    weights: str | None = None,
    categories: tuple[str, ...] | None = None,
    min_score: float | None = None,
) -> dict:
    """Clear plates ``0..scenes-1`` of run ``seed`` with ``policy`` and summarise.

    ``weights``: a checkpoint root for the model policy's decision model (``<weights>/<hand>``;
    default the shipped one); ``categories``: builtin categories to draw objects from;
    ``min_score``: the planner's exploit-mode score threshold (None: its default; an attempt
    whose plan returns no grasp executes nothing and counts towards the plate's failures in a
    row).

    Returns:
        A JSON-able dict: ``policy``, ``success_rate`` (successes / executed trials),
        ``trials``, ``successes``, ``per_category`` ({category: {trials, successes,
        success_rate}}), ``picks_per_hour``, ``plan_ms_median``, ``per_object`` ({name:
        {instances, picked, trials, successes, success_rate}}), and context: ``hand``,
        ``ranking`` (the planner's ``models["ranking"]``: explore, decision-model or
        antipodal-prior), ``scenes``, ``seed``, ``objects``, ``objects_total``, ``picked``
        (objects lifted off), ``cleared_plates``, ``no_grasp`` (attempts without a grasp),
        ``reasons`` (trial outcomes), ``sim_hours``, ``gap_s``, ``wall_s``, ``workers``,
        ``trials_per_s`` (wall clock, all workers) and ``trials_per_s_per_worker``.
    """
    pol = POLICIES[policy]
    if weights is not None:
        pol = replace(pol, weights=str(weights))
    if min_score is not None:
        pol = replace(pol, min_score=float(min_score))
    src = ObjectSource(objects, tuple(categories) if categories else None)
    plates: list[Plate] = []
    t0 = time.perf_counter()
    with PlateRunner(seed, pol, src, workers) as runner:
        pending: deque = deque()
        todo = iter(range(scenes))
        for i in todo:
            pending.append(runner.submit(i))
            if len(pending) >= runner.window:
                break
        while pending:
            plates.append(pending.popleft().result())
            nxt = next(todo, None)
            if nxt is not None:
                pending.append(runner.submit(nxt))
            if progress:
                print(f"  plate {len(plates)}/{scenes}", flush=True)
    wall = time.perf_counter() - t0
    summary = summarise(plates, policy, pol.hand, seed, src, wall, runner.workers)
    summary["weights"] = pol.weights
    summary["min_score"] = pol.min_score
    return summary


def summarise(
    plates: list[Plate],
    policy: str,
    hand: str,
    seed: int,
    src: ObjectSource,
    wall_s: float,
    workers: int,
) -> dict:
    """The benchmark dict of ``bench`` from cleared plates."""
    atts = [a for p in plates for a in p.attempts]
    done = [a for a in atts if a.executed]
    succ = sum(a.success for a in done)
    per = _tally(done, lambda a: a.target_category)
    sim_s = sum(a.sim_time for a in done) + GAP_S * len(done)
    rankings = sorted({p.ranking for p in plates if p.ranking})
    plan = [a.plan_ms for a in atts]
    return {
        "policy": policy,
        "success_rate": succ / len(done) if done else 0.0,
        "trials": len(done),
        "successes": int(succ),
        "per_category": per,
        "per_object": _per_object(plates),
        "picks_per_hour": succ / (sim_s / 3600.0) if sim_s > 0 else 0.0,
        "plan_ms_median": float(np.median(plan)) if plan else 0.0,
        "hand": hand,
        "ranking": rankings[0] if len(rankings) == 1 else ",".join(rankings),
        "scenes": len(plates),
        "seed": int(seed),
        "objects": src.spec,
        "categories": list(src.categories) if src.categories else None,
        "objects_total": sum(p.num_objects for p in plates),
        "picked": sum(p.picked for p in plates),
        "cleared_plates": sum(p.picked == p.num_objects for p in plates),
        "no_grasp": sum(not a.executed for a in atts),
        "reasons": dict(sorted(Counter(a.reason for a in done).items())),
        "sim_hours": sim_s / 3600.0,
        "gap_s": GAP_S,
        "wall_s": wall_s,
        "workers": workers,
        "trials_per_s": len(done) / wall_s if wall_s > 0 else 0.0,
        "trials_per_s_per_worker": len(done) / wall_s / workers if wall_s > 0 else 0.0,
    }


def _tally(done: list, key) -> dict[str, dict]:
    """{key(attempt) or "unknown": {trials, successes, success_rate}} over executed attempts."""
    per: dict[str, dict] = {}
    for a in done:
        c = per.setdefault(key(a) or "unknown", {"trials": 0, "successes": 0})
        c["trials"] += 1
        c["successes"] += int(a.success)
    for c in per.values():
        c["success_rate"] = c["successes"] / c["trials"]
    return dict(sorted(per.items()))


def _per_object(plates: list[Plate]) -> dict[str, dict]:
    """{object name: {instances, picked, trials, successes, success_rate}}: builtin names are
    ``<category>-<kind>``, a folder's are its file stems. Trials count by the aimed-at object."""
    done = [a for p in plates for a in p.attempts if a.executed]
    tried = _tally(done, lambda a: a.target_name)
    names = Counter(n for p in plates for n in p.names)
    picked = Counter(p.names[a.held] for p in plates for a in p.attempts if a.success)
    never = {"trials": 0, "successes": 0, "success_rate": 0.0}
    return {
        n: {"instances": names[n], "picked": picked[n], **tried.get(n, never)}
        for n in sorted(names.keys() | tried.keys())
    }


def format_report(r: dict) -> str:
    """Human-readable summary of a ``bench`` dict."""
    lines = [
        f"policy {r['policy']} (hand {r['hand']}, ranking {r['ranking']}), {r['scenes']} plates, "
        f"{r['objects_total']} objects, seed {r['seed']}",
        f"success {r['success_rate']:.1%} ({r['successes']}/{r['trials']} trials; "
        f"{r['no_grasp']} attempts without a grasp); picked {r['picked']}/{r['objects_total']}, "
        f"{r['cleared_plates']} plates cleared",
        f"{'category':<14} {'trials':>6} {'success':>8}",
    ]
    for name, c in r["per_category"].items():
        lines.append(f"{name:<14} {c['trials']:>6} {c['success_rate']:>8.1%}")
    if r["objects"] != "builtin":  # a folder: which of its objects fail
        lines.append(f"{'object':<24} {'on plates':>9} {'picked':>6} {'trials':>6} {'success':>8}")
        for name, c in r["per_object"].items():
            lines.append(
                f"{name:<24} {c['instances']:>9} {c['picked']:>6} {c['trials']:>6} "
                f"{c['success_rate']:>8.1%}"
            )
    lines += [
        f"outcomes: {', '.join(f'{k} {v}' for k, v in r['reasons'].items())}",
        f"picks/hour {r['picks_per_hour']:.0f} (simulated trial time + {r['gap_s']} s per "
        f"attempt); plan median {r['plan_ms_median']:.0f} ms",
        f"{r['trials_per_s']:.2f} trials/s wall on {r['workers']} worker(s) "
        f"({r['trials_per_s_per_worker']:.2f} per worker), {r['wall_s']:.0f} s",
    ]
    return "\n".join(lines)


def write_json(r: dict, path: str | Path) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(r, indent=2, sort_keys=False) + "\n")
