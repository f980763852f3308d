"""Active data collection against the paper's random exploration, at the same budget (issue 5's
moonshot: reach with <= 1000 trials what the paper reached with 4500).

Both pools start from the same 250 exploration trials (``sim collect``, seed ``--seed``):

* explore-N: the exploration run continued to N trials (the paper's policy throughout);
* active-N: three more rounds of (N - 250) / 3 trials each, ``sim collect --policy uncertain``
  with the model trained on everything collected so far: the exploration policy, but each
  seed's grasp type is drawn in proportion to that model's uncertainty p·(1-p).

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
        secs = {"explore": shared, "active": shared}
        explore = root / "explore.db"
        shutil.copyfile(start, explore)
        secs["explore"] += _collect(explore, args.trials, args.seed, args.workers)
        pool, model, rounds = [start], root / "active-0", []
        _train(pool, model, recipe)
        for r in range(1, ROUNDS + 1):
            store = root / f"active-{r}.db"
            active = ["--policy", "uncertain", "--weights", str(model)]
            secs["active"] += _collect(store, step, args.seed + r, args.workers, *active)
            rounds.append(_success(store))
            pool.append(store)
            model = root / f"active-{r}"
            _train(pool, model, recipe, *(["--holdout", "100"] if r == ROUNDS else []))
        base = root / "explore-model"
        _train([explore], base, recipe, "--holdout", "100")
        cards = {
            lab: json.loads((m / "inspire" / "model_card.json").read_text())
            for lab, m in (("explore", base), ("active", model))
        }
        variants = [(f"explore-{args.trials}", base), (f"active-{args.trials}", model)]
        plates = argparse.Namespace(**{**vars(args), "seed": args.bench_seed})
        mixed = [(lab, _bench("model", plates, w, None)) for lab, w in variants]
        adv = [(lab, _bench("model", plates, w, ["adversarial"])) for lab, w in variants]
        collected = {"explore": _success(explore), "active": ", ".join(rounds)}

    head = ["pool", "collection success", "held-out acc.", "mixed success %", "picked",
            "adversarial success %", "picked", "collection s"]  # fmt: skip
    rows = []
    for (lab, m), (_, a), key in zip(mixed, adv, ("explore", "active"), strict=True):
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
            f"Budget {args.trials} trials per pool, both starting from the same {START} "
            f"exploration trials (seed {args.seed}); active: {ROUNDS} rounds of {step} "
            f"trials (`sim collect --policy uncertain`, seeds {args.seed + 1}–"
            f"{args.seed + ROUNDS}), each with the model trained on everything before it. "
            "Models: the shipped recipe (raw points), `--holdout 100`. Closed loop: "
            f"`sim bench --policy model --weights ...`, {args.scenes} mixed and "
            f"{args.adversarial_scenes} adversarial plates, seed {args.bench_seed} (the "
            "plates of `bench/sim_success.py`).",
            table(head, rows),
            "Collection success: the share of successful trials while collecting (explore: "
            "all N; active: per round). Held-out accuracy: each pool's own 100 held-out "
            "trials. Collection s: wall clock of the pool's collection runs.",
        ]
    )
    write_section("active_learning", body)


if __name__ == "__main__":
    main()
