"""Active and on-policy data collection against the paper's random exploration, at the same
budget (issue 5's moonshot: reach with <= 1000 trials what the paper reached with 4500).

All pools start from the same 250 exploration trials (``sim collect``, seed ``--seed``):

* explore-N: the exploration run continued to N trials (the paper's policy throughout);
* active-N: three more rounds of (N - 250) / 3 trials each, ``sim collect --policy uncertain``
  with the model trained on everything collected so far: the exploration policy, but each
  seed's grasp type is drawn in proportion to that model's uncertainty p·(1-p);
* on-policy-N: the same rounds with ``sim collect --policy model``: the planner in exploit
  mode with that model, one of its 5 best grasps executed, so the trials land where the model
  would act.

Each model is trained with the shipped recipe (raw-point input, hidden width and seed of the
shipped card, ``--holdout 100``), then ``multigrasp sim bench`` clears the same unseen plates as
``bench/sim_success.py`` (mixed and adversarial, seed 0). Writes the ``active_learning``
section of bench/RESULTS.md.

Usage: python bench/active_learning.py [--trials 1000] [--seed 30] [--scenes 30]
       [--adversarial-scenes 15] [--workers 2] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import table, write_section  # noqa: E402
from sim_success import CLI, SHIPPED, _bench  # noqa: E402

ROUNDS = 3  # active rounds after the shared exploration start
START = 250  # exploration trials both pools share


def _collect(out: Path, trials: int, seed: int, workers: int, *extra: str) -> float:
    """Collect into ``out`` up to ``trials``; returns the wall-clock seconds."""
    t0 = time.perf_counter()
    cmd = [*CLI, "sim", "collect", "--trials", str(trials), "--seed", str(seed),
           "--out", str(out), "--workers", str(workers), "--no-progress", *extra]  # fmt: skip
    subprocess.run(cmd, check=True)
    return time.perf_counter() - t0


def _train(stores: list[Path], out: Path, recipe: list[str], *extra: str) -> dict:
    cmd = [*CLI, "train", "--trials", *map(str, stores), "--hand", "inspire", "--no-progress",
           "--input", "points", "--out", str(out / "inspire"), *recipe, *extra]  # fmt: skip
    subprocess.run(cmd, check=True)
    return json.loads((out / "inspire" / "model_card.json").read_text())


def _rounds(root: Path, key: str, policy: str, start: Path, step: int, args, recipe):
    """(model, collection success per round, collection s): ``ROUNDS`` rounds of ``step``
    trials with ``sim collect --policy policy``, each with the model trained on the start and
    every round before it; the last model holds out 100 trials."""
    pool, model, rounds, secs = [start], root / f"{key}-0", [], 0.0
    _train(pool, model, recipe)
    for r in range(1, ROUNDS + 1):
        store = root / f"{key}-{r}.db"
        opts = ["--policy", policy, "--weights", str(model)]
        secs += _collect(store, step, args.seed + r, args.workers, *opts)
        rounds.append(_success(store))
        pool.append(store)
        model = root / f"{key}-{r}"
        _train(pool, model, recipe, *(["--holdout", "100"] if r == ROUNDS else []))
    return model, ", ".join(rounds), secs


def _success(store: Path) -> str:
    """The share of successful trials in a store, as text."""
    from multigrasp.trials import TrialStore

    with TrialStore(store) as st:
        ok = st.read().success
    return f"{100.0 * ok.mean():.1f} % of {len(ok)}" if len(ok) else "n/a"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=1000, help="the budget N of each pool")
    ap.add_argument("--seed", type=int, default=30, help="collection seed (rounds: seed+1..)")
    ap.add_argument("--scenes", type=int, default=30)
    ap.add_argument("--adversarial-scenes", type=int, default=15)
    ap.add_argument("--bench-seed", type=int, default=0, help="plates of the closed-loop bench")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--keep", default=None, help="keep the stores and models in this folder")
    args = ap.parse_args()
    if args.trials <= START or (args.trials - START) % ROUNDS:
        ap.error(f"--trials must exceed {START} by a multiple of {ROUNDS}")
    card = json.loads((SHIPPED / "inspire" / "model_card.json").read_text())["training"]
    recipe = ["--hidden", str(card["hidden"]), "--seed", str(card["seed"])]
    step = (args.trials - START) // ROUNDS
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep or tmp)
        root.mkdir(parents=True, exist_ok=True)
        start = root / "explore-start.db"
        shared = _collect(start, START, args.seed, args.workers)
        secs = {"explore": shared}
        explore = root / "explore.db"
        shutil.copyfile(start, explore)
        secs["explore"] += _collect(explore, args.trials, args.seed, args.workers)
        base = root / "explore-model"
        _train([explore], base, recipe, "--holdout", "100")
        models, collected = {"explore": base}, {"explore": _success(explore)}
        for key, policy in (("active", "uncertain"), ("on-policy", "model")):
            models[key], collected[key], secs[key] = _rounds(
                root, key, policy, start, step, args, recipe
            )
            secs[key] += shared
        cards = {
            key: json.loads((m / "inspire" / "model_card.json").read_text())
            for key, m in models.items()
        }
        variants = [(f"{key}-{args.trials}", m) for key, m in models.items()]
        plates = argparse.Namespace(**{**vars(args), "seed": args.bench_seed})
        mixed = [(lab, _bench("model", plates, w, None)) for lab, w in variants]
        adv = [(lab, _bench("model", plates, w, ["adversarial"])) for lab, w in variants]

    head = ["pool", "collection success", "held-out acc.", "mixed success %", "picked",
            "adversarial success %", "picked", "collection s"]  # fmt: skip
    rows = []
    for (lab, m), (_, a), key in zip(mixed, adv, models, strict=True):
        rows.append([
            lab,
            collected[key],
            100.0 * cards[key]["metrics"]["accuracy"],
            100.0 * m["success_rate"], f"{m['picked']}/{m['objects_total']}",
            100.0 * a["success_rate"], f"{a['picked']}/{a['objects_total']}",
            secs[key],
        ])  # fmt: skip
    body = "\n\n".join(
        [
            f"Budget {args.trials} trials per pool, all starting from the same {START} "
            f"exploration trials (seed {args.seed}); active and on-policy: {ROUNDS} rounds of "
            f"{step} trials (`sim collect --policy uncertain`, resp. `--policy model`, seeds "
            f"{args.seed + 1}–{args.seed + ROUNDS}), each with the model trained on "
            "everything before it. "
            "Models: the shipped recipe (raw points), `--holdout 100`. Closed loop: "
            f"`sim bench --policy model --weights ...`, {args.scenes} mixed and "
            f"{args.adversarial_scenes} adversarial plates, seed {args.bench_seed} (the "
            "plates of `bench/sim_success.py`).",
            table(head, rows),
            "Collection success: the share of successful trials while collecting (explore: "
            "all N; active and on-policy: per round). Held-out accuracy: each pool's own 100 "
            "held-out trials. Collection s: wall clock of the pool's collection runs.",
        ]
    )
    write_section("active_learning", body)


if __name__ == "__main__":
    main()
