"""Closed-loop benchmark (``multigrasp sim bench``): clear N plates with one policy and report
success per category, picks per hour and planning time.

A cell is judged by what is left on the plate as much as by the attempts that work, so every
run reports both side by side: **completion** (objects picked / objects on the plates, also
per category and per object), plates cleared, **success per attempt** (successes / executed
trials), attempts without a grasp, and picks per hour.

Picks per hour (``picks_per_hour``) count the cell's clock: the simulated time of every executed
trial (approach, close, lift 0.2 m, 1 s shaken hold), a fixed ``GAP_S`` = 2.24 s per executed
attempt for what the simulator does not move (the arm's free-space motion to the pre-grasp and
the place motion: the paper's grasp-and-place overhead) and the measured planning time of every
attempt, those without a grasp included. ``picks_per_hour_robot`` leaves planning out (a cell
that plans while the arm places the previous object). Settling between trials is a simulation
artefact and is not counted.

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

from .clearing import MAX_FAILURES, POLICIES, ObjectSource, Plate, PlateRunner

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
    max_failures: int = MAX_FAILURES,
    fallback: str = "none",
    plan_options: dict | None = None,
) -> dict:
    """Clear plates ``0..scenes-1`` of run ``seed`` with ``policy`` and summarise.

    ``weights``: a checkpoint root for the model policy's decision model (``<weights>/<hand>``;
    default the shipped one); ``categories``: builtin categories to draw objects from;
    ``min_score``: the planner's exploit-mode score threshold (None: its default; an attempt
    whose plan returns no grasp executes nothing and counts towards the plate's failures in a
    row); ``max_failures``: attempts in a row without a success that end a plate (the stop
    rule); ``fallback``: the plate-level policy when no grasp passes the cut
    (``clearing.FALLBACKS``: ``"none"``, ``"below-cut"`` to execute the best grasp below it,
    ``"wider"`` to plan again with a wider search first, ``"look-again"`` to plan again from a
    camera moved over an object the image border cuts);
    ``plan_options``: further plan options for every plan (``Policy.plan_options``).

    Returns:
        A JSON-able dict: ``policy``, ``success_rate`` (successes / executed trials),
        ``trials``, ``successes``, ``completion`` (picked / objects_total), ``per_category``
        ({category: {trials, successes, success_rate, objects, picked, completion}}),
        ``picks_per_hour`` (planning included), ``picks_per_hour_robot`` (without),
        ``plan_ms_median``, ``per_object`` ({name: {instances, picked, trials, successes,
        success_rate}}), ``fallback`` (the policy), ``fallback_trials`` and
        ``fallback_successes`` (trials executed below the cut), ``wider_trials`` and
        ``wider_successes`` (trials the ``"wider"`` policy's second plan found),
        ``max_failures``, and context: ``hand``,
        ``ranking`` (the planner's ``models["ranking"]``: explore, decision-model or
        antipodal-prior), ``scenes``, ``seed``, ``objects``, ``objects_total``, ``picked``
        (objects lifted off), ``cleared_plates``, ``no_grasp`` (attempts without a grasp),
        ``reasons`` (trial outcomes), ``no_grasp_stages`` (attempts without a grasp by the
        planner stage that ran out, ``clearing.no_grasp_stage``), ``fallback_stages`` (the
        same for the fallback trials' first plan), ``left`` ({object name: instances not
        picked}), ``sim_hours``, ``gap_s``, ``wall_s``, ``workers``,
        ``trials_per_s`` (wall clock, all workers) and ``trials_per_s_per_worker``.
    """
    pol = POLICIES[policy]
    if weights is not None:
        pol = replace(pol, weights=str(weights))
    if min_score is not None:
        pol = replace(pol, min_score=float(min_score))
    if fallback != pol.fallback:
        pol = replace(pol, fallback=fallback)
    if plan_options:
        pol = replace(pol, plan_options=tuple(sorted(plan_options.items())))
    src = ObjectSource(objects, tuple(categories) if categories else None)
    plates: list[Plate] = []
    t0 = time.perf_counter()
    with PlateRunner(seed, pol, src, workers, max_failures=max_failures) as runner:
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
    summary["fallback"] = pol.fallback
    summary["max_failures"] = int(max_failures)
    summary["plan_options"] = dict(pol.plan_options)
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
    per = _per_category(plates, done)
    sim_s = sum(a.sim_time for a in done) + GAP_S * len(done)
    plan = [a.plan_ms for a in atts]
    cell_s = sim_s + sum(plan) / 1e3
    rankings = sorted({p.ranking for p in plates if p.ranking})
    total = sum(p.num_objects for p in plates)
    picked = sum(p.picked for p in plates)
    fell = [a for a in done if a.fallback]
    wide = [a for a in done if a.wider]
    return {
        "policy": policy,
        "success_rate": succ / len(done) if done else 0.0,
        "trials": len(done),
        "successes": int(succ),
        "completion": picked / total if total else 0.0,
        "per_category": per,
        "per_object": _per_object(plates),
        "picks_per_hour": succ / (cell_s / 3600.0) if cell_s > 0 else 0.0,
        "picks_per_hour_robot": succ / (sim_s / 3600.0) if sim_s > 0 else 0.0,
        "plan_ms_median": float(np.median(plan)) if plan else 0.0,
        "fallback_trials": len(fell),
        "fallback_successes": int(sum(a.success for a in fell)),
        "wider_trials": len(wide),
        "wider_successes": int(sum(a.success for a in wide)),
        "hand": hand,
        "ranking": rankings[0] if len(rankings) == 1 else ",".join(rankings),
        "scenes": len(plates),
        "seed": int(seed),
        "objects": src.spec,
        "categories": list(src.categories) if src.categories else None,
        "objects_total": total,
        "picked": picked,
        "cleared_plates": sum(p.picked == p.num_objects for p in plates),
        "no_grasp": sum(not a.executed for a in atts),
        "no_grasp_stages": dict(sorted(Counter(a.why for a in atts if not a.executed).items())),
        "fallback_stages": dict(sorted(Counter(a.why for a in fell).items())),
        "left": _left(plates),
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


def _per_category(plates: list[Plate], done: list) -> dict[str, dict]:
    """{category: {trials, successes, success_rate, objects, picked, completion}}: trials by
    the aimed-at object's category, objects and picks by the plates' own objects."""
    per = _tally(done, lambda a: a.target_category)
    objects = Counter(c for p in plates for c in p.categories)
    picked = Counter(p.categories[a.held] for p in plates for a in p.attempts if a.success)
    never = {"trials": 0, "successes": 0, "success_rate": 0.0}
    out = {}
    for c in sorted(per.keys() | objects.keys()):
        n = objects[c]
        out[c] = {
            **per.get(c, never),
            "objects": n,
            "picked": picked[c],
            "completion": picked[c] / n if n else 0.0,
        }
    return out


def _left(plates: list[Plate]) -> dict[str, int]:
    """{object name: instances not picked when the plates ended}, most first (still on the
    table or knocked off it: both are left for the cell)."""
    left: Counter = Counter()
    for p in plates:
        held = {a.held for a in p.attempts if a.success}
        left.update(n for i, n in enumerate(p.names) if i not in held)
    return dict(left.most_common())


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
        f"completion {r['completion']:.1%} (picked {r['picked']}/{r['objects_total']}, "
        f"{r['cleared_plates']}/{r['scenes']} plates cleared); success {r['success_rate']:.1%} "
        f"({r['successes']}/{r['trials']} trials; {r['no_grasp']} attempts without a grasp; "
        f"fallback {r['fallback']}: {r['fallback_successes']}/{r['fallback_trials']} below the "
        f"cut, {r['wider_successes']}/{r['wider_trials']} found wider; stop after "
        f"{r['max_failures']} failures in a row)",
        f"{'category':<14} {'objects':>7} {'picked':>6} {'done':>6} {'trials':>6} {'success':>8}",
    ]
    for name, c in r["per_category"].items():
        lines.append(
            f"{name:<14} {c['objects']:>7} {c['picked']:>6} {c['completion']:>6.0%} "
            f"{c['trials']:>6} {c['success_rate']:>8.1%}"
        )
    if r["objects"] != "builtin":  # a folder: which of its objects fail
        lines.append(f"{'object':<24} {'on plates':>9} {'picked':>6} {'trials':>6} {'success':>8}")
        for name, c in r["per_object"].items():
            lines.append(
                f"{name:<24} {c['instances']:>9} {c['picked']:>6} {c['trials']:>6} "
                f"{c['success_rate']:>8.1%}"
            )
    lines += [
        f"outcomes: {', '.join(f'{k} {v}' for k, v in r['reasons'].items())}",
        "no grasp, by the stage that ran out: "
        + (", ".join(f"{k} {v}" for k, v in r.get("no_grasp_stages", {}).items()) or "none"),
        f"picks/hour {r['picks_per_hour']:.0f} (simulated trial time + {r['gap_s']} s per "
        f"attempt + planning; {r['picks_per_hour_robot']:.0f} without planning); plan median "
        f"{r['plan_ms_median']:.0f} ms",
        f"{r['trials_per_s']:.2f} trials/s wall on {r['workers']} worker(s) "
        f"({r['trials_per_s_per_worker']:.2f} per worker), {r['wall_s']:.0f} s",
    ]
    return "\n".join(lines)


def write_json(r: dict, path: str | Path) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(r, indent=2, sort_keys=False) + "\n")
