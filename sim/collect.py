"""Simulated data collection (``multigrasp sim collect``): the paper's exploration policy on
many plates, every executed trial written to the SQLite trial store (docs/design.md §12).

``policy="model"`` collects on-policy instead: the decision model (shipped, or ``weights``)
ranks and one of its 5 best collision-free grasps is executed (``clearing.POLICIES
["model-sample"]``); a model trained on exploration trials and then on these learns from its
own confident mistakes (one round of DAgger). ``policy="uncertain"`` is active collection: the
exploration policy, but each seed's grasp type is drawn in proportion to the decision model's
uncertainty p·(1-p) there (``clearing.POLICIES["explore-uncertain"]``), so the trials go where
the model cannot yet tell success from failure.

Plates ``0, 1, 2, ...`` of a run are cleared in order of index (``sim.clearing``) until ``N``
trials are written. Each trial's ``trial_id`` is a pure function of the run and its place in it,
``sim-<hand>-<objects>-s<seed>-p<plate>-t<trial>`` (``trial`` counts executed grasps on the
plate; an on-policy run puts its policy after ``<objects>``), and a plate's trials are a pure
function of ``(seed, plate)``. So:

* resuming after a kill re-clears only plates whose trials are not all stored; re-inserting a
  stored trial is a no-op in the store (same id, same content), so nothing is written twice and
  nothing is lost;
* the trials of a run with ``N`` are the first ``N`` trials in plate order, whether written in
  one go or in several interrupted ones;
* a plate's trials carry ``plate_trials`` (how many it has), and the parent writes a plate's
  trials in order, so the stored prefix of a plate tells whether it is complete, or holds as
  many trials as a smaller N needs; only other plates are cleared again.

If a re-cleared plate diverges from its stored trials (the planner is not guaranteed to be
bit-reproducible across processes: rare last-bit differences in its plane fit can change a
grasp), the stored trials win and only the missing ids are written: still nothing twice and
nothing lost, and ``CollectStats.diverged`` counts them.

Plates with no executed trial (the planner found nothing) are not recorded and are re-cleared
on a resume; that costs time, never data.

Worker processes clear plates; only the parent writes to the store, so there is one writer.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from multigrasp.models.features import pack_neighbourhood
from multigrasp.trials import Trial, TrialStore

from .clearing import POLICIES, Attempt, ObjectSource, Plate, PlateRunner, Policy

__all__ = ["CollectStats", "collect", "trial_id", "trial_of"]

#: plates in a row without a single executed trial after which collection gives up
MAX_EMPTY_PLATES = 50


@dataclass
class CollectStats:
    """What one ``collect`` call did.

    Attributes:
        trials: trials of the run now in the store (<= the requested N).
        written: trials this call inserted; present: trials found already stored.
        successes: successful trials among ``trials`` that this call saw (written or present
            in plates it re-cleared), i.e. the running success of the call.
        seen: trials this call cleared (written or re-cleared).
        diverged: re-cleared trials whose content differed from the stored one (kept as
            stored). Should be 0; the planner is not always bit-reproducible (see module doc).
        plates_cleared: plates cleared by this call; plates_skipped: complete plates skipped.
        wall_s: wall-clock seconds; trials_per_s: cleared trials (written or re-cleared) / s.
        stage_s: worker seconds of the plates this call cleared, by stage: ``render``, ``plan``
            (every attempt's), ``trial`` (the executed grasps' physics), ``other`` (scene
            generation, the MuJoCo model, settling between attempts).
    """

    trials: int = 0
    written: int = 0
    present: int = 0
    successes: int = 0
    seen: int = 0
    diverged: int = 0
    plates_cleared: int = 0
    plates_skipped: int = 0
    wall_s: float = 0.0
    stage_s: dict[str, float] = field(
        default_factory=lambda: dict.fromkeys(("render", "plan", "trial", "other"), 0.0)
    )

    def add_plate(self, plate: Plate) -> None:
        """Count a cleared plate's worker time into ``stage_s``."""
        render = sum(a.render_ms for a in plate.attempts) / 1e3
        plan = sum(a.plan_ms for a in plate.attempts) / 1e3
        trial = sum(a.trial_wall_s for a in plate.attempts if a.executed)
        other = plate.wall_s - render - plan - trial
        for k, v in zip(self.stage_s, (render, plan, trial, other), strict=True):
            self.stage_s[k] += v

    @property
    def trials_per_s(self) -> float:
        return self.seen / self.wall_s if self.wall_s > 0 else 0.0


def trial_id(
    hand: str, objects_tag: str, seed: int, plate: int, trial: int, policy: str = "explore"
) -> str:
    """The deterministic id of trial ``trial`` of plate ``plate`` of a run (the exploration
    policy's ids carry no policy name: they predate the others)."""
    run = objects_tag if policy == "explore" else f"{objects_tag}-{policy}"
    return f"sim-{hand}-{run}-s{int(seed)}-p{int(plate)}-t{int(trial)}"


def trial_of(att: Attempt, plate: Plate, policy: Policy, objects_tag: str, seed: int) -> Trial:
    """The store row of an executed attempt. Metadata holds only reproducible values (no wall
    times), so a re-cleared plate yields byte-identical rows and a resumed insert is a no-op."""
    n = sum(a.executed for a in plate.attempts)
    return Trial(
        hand=policy.hand,
        representation=att.features,
        angle_index=att.a,
        depth_index=att.d,
        grasp_type_index=att.c,
        success=att.success,
        source="sim",
        trial_id=trial_id(policy.hand, objects_tag, seed, plate.index, att.trial, policy.name),
        metadata={
            "policy": policy.name,
            "hand": policy.hand,
            "objects": objects_tag,
            "seed": int(seed),
            "scene_index": plate.index,
            "scene_seed": plate.scene_seed,
            "num_objects": plate.num_objects,
            "attempt": att.attempt,
            "trial": att.trial,
            "plate_trials": n,
            "object_id": att.target,
            "object_name": att.target_name,
            "category": att.target_category,
            "held_index": att.held,
            "reason": att.reason,
            "score": round(att.score, 6),
            "sim_time": round(att.sim_time, 6),
            "neighbourhood": pack_neighbourhood(att.neighbourhood),
        },
    )


def _require_checkpoint(hand: str, weights: str | None) -> None:
    """Refuse an on-policy run without a loadable decision model for ``hand`` (the planner
    would silently rank by the antipodal prior, and the trials would not be on-policy).

    Raises:
        CheckpointError: none under ``<weights or the shipped weights>/<hand>``, or unusable.
    """
    from multigrasp.models.decision import WEIGHTS_DIR, load_checkpoint
    from multigrasp.models.train import hand_dims

    dims = hand_dims(hand)
    root = Path(weights) if weights is not None else WEIGHTS_DIR
    load_checkpoint(root / hand, hand, dims.num_angles, dims.num_depths, dims.num_types)


def _stored_plate(
    store: TrialStore, ids: Callable[[int, int], str], plate: int
) -> tuple[int, bool]:
    """(k, complete): the plate's trials 0..k-1 are stored, and they are all of its trials."""
    first = store.get(ids(plate, 0))
    if first is None:
        return 0, False
    n = int(first.metadata.get("plate_trials", 0))
    k = 1
    while k < n and store.get(ids(plate, k)) is not None:
        k += 1
    return k, k == n


def collect(
    out: str,
    trials: int,
    seed: int = 0,
    hand: str = "inspire",
    objects: str = "builtin",
    workers: int = 2,
    progress: bool = True,
    on_trial: Callable[[Trial, bool], None] | None = None,
    policy: str = "explore",
    weights: str | None = None,
    categories: tuple[str, ...] | None = None,
) -> CollectStats:
    """Collect the first ``trials`` trials of run ``seed`` into the store at ``out``.

    Args:
        out: SQLite trial store path (created if missing).
        trials: N, the run's trial count to reach.
        seed: the run's seed (plate i's scene comes from ``plate_seed(seed, i)``).
        hand: shipped hand profile executing the policy.
        objects: ``"builtin"`` or a folder of mesh files and URDFs.
        workers: processes clearing plates (1: in this process).
        progress: show a tqdm bar (trials/s, running success).
        on_trial: called after each trial is handled with (trial, created) (tests use it to
            simulate a kill).
        policy: ``"explore"`` (the paper's), ``"model"`` (on-policy) or ``"uncertain"``
            (active), see the module doc.
        weights: checkpoint root of the model policy's decision model (``<weights>/<hand>``);
            None: the shipped one.
        categories: builtin categories to draw objects from (None: the default six); they
            are part of the trial ids (``builtin-<categories>``), so runs never collide.

    Raises:
        CheckpointError: ``policy="model"`` or ``"uncertain"`` without a usable checkpoint
            for ``hand``.

    Returns:
        ``CollectStats``.
    """
    from tqdm import tqdm

    if policy == "explore":
        pol = replace(POLICIES["explore"], hand=hand)
    elif policy in ("model", "uncertain"):
        name = "model-sample" if policy == "model" else "explore-uncertain"
        pol = replace(POLICIES[name], hand=hand, weights=weights)
        _require_checkpoint(hand, weights)
    else:
        raise ValueError(f"unknown collection policy {policy!r}: 'explore', 'model' or 'uncertain'")
    src = ObjectSource(objects, tuple(categories) if categories else None)
    tag = src.tag
    stats = CollectStats()
    t0 = time.perf_counter()

    def ids(plate: int, trial: int) -> str:
        return trial_id(hand, tag, seed, plate, trial, pol.name)

    bar = tqdm(total=trials, unit="trial", disable=not progress, dynamic_ncols=True)
    with TrialStore(out) as store, PlateRunner(seed, pol, src, workers) as runner:
        pending: deque = deque()
        next_plate, empty_run = 0, 0
        while stats.trials < trials:
            while len(pending) < runner.window:
                k, complete = _stored_plate(store, ids, next_plate)
                pending.append((next_plate, k, None if complete else runner.submit(next_plate)))
                next_plate += 1
            index, k, job = pending.popleft()
            if job is None or k >= trials - stats.trials:
                # stored (completely, or as far as this N needs): count it, clear nothing
                if job is not None:
                    job.cancel()
                k = min(k, trials - stats.trials)
                stats.trials += k
                stats.present += k
                stats.plates_skipped += 1
                bar.update(k)
                continue
            plate: Plate = job.result()
            stats.plates_cleared += 1
            stats.add_plate(plate)
            done = [a for a in plate.attempts if a.executed]
            empty_run = 0 if done else empty_run + 1
            if empty_run >= MAX_EMPTY_PLATES:
                raise RuntimeError(f"{MAX_EMPTY_PLATES} plates in a row without a grasp")
            for att in done[: trials - stats.trials]:
                trial = trial_of(att, plate, pol, tag, seed)
                old = store.get(trial.trial_id)
                if old is None:
                    _, created = store.insert(trial)
                else:  # already stored: the stored trial wins (see ``diverged``)
                    created = False
                    stats.diverged += int(old._content() != trial._content())
                stats.trials += 1
                stats.seen += 1
                stats.written += int(created)
                stats.present += int(not created)
                stats.successes += int(att.success)
                stats.wall_s = time.perf_counter() - t0
                bar.update(1)
                bar.set_postfix(
                    success=f"{stats.successes / stats.seen:.0%}", plate=index, refresh=False
                )
                if on_trial is not None:
                    on_trial(trial, created)
        for _, _, job in pending:
            if job is not None:
                job.cancel()
    bar.close()
    stats.wall_s = time.perf_counter() - t0
    return stats
