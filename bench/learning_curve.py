"""Learning curve of the decision model: held-out accuracy vs. training trials (paper Fig. 7).

Sizes {100, 250, 500, 1000, 2000, 4500} (those the store has, plus "all") × 3 random subsets,
one fixed held-out split (500, or 10 % below 1000 trials), the paper's training recipe, for
five models: the paper's (per-angle outputs), ours (one set of weights for every angle), the
ablation (raw point features, the shipped input), the same with ``--rotate 4`` (every trial
turned about its approach axis by up to ±60° per step) and both (the representation and the
point embedding side by side); the last three only where the store holds neighbourhoods. Writes the
table into bench/RESULTS.md (section ``learning_curve``) and the plot next to it as
bench/learning_curve.png.

Usage: python bench/learning_curve.py --trials trials.db --hand inspire [--repeats 3]
       python bench/learning_curve.py --synthetic 5000   # planted-rule data, to check the code
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import RESULTS, table, write_section  # noqa: E402

from multigrasp.models.evaluate import (  # noqa: E402
    CURVE_HEADER,
    CURVE_SIZES,
    PAPER_ANCHORS,
    curve_rows,
    learning_curve,
    plot_curve,
)
from multigrasp.models.train import TrainConfig, write_synthetic_trials  # noqa: E402

PNG = RESULTS.parent / "learning_curve.png"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--trials", help="the trial store (SQLite) from `multigrasp sim collect`")
    src.add_argument("--synthetic", type=int, help="write N planted-rule trials and use them")
    ap.add_argument("--hand", default="inspire")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sizes", type=int, nargs="+", default=list(CURVE_SIZES))
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        trials = args.trials
        if args.synthetic:
            trials = str(Path(tmp) / "synthetic.sqlite")
            write_synthetic_trials(trials, args.synthetic, hand=args.hand, seed=args.seed)
        variants = {
            "paper (per-angle outputs)": {},
            "ours (angle-shared)": {"angle_shared": True},
        }
        if not args.synthetic:
            variants["ablation (raw points)"] = {"input": "points"}
            variants["raw points, rotate 4"] = {"input": "points", "rotate": 4}
            variants["both (representation + points)"] = {"input": "both"}
        curves, start = {}, time.perf_counter()
        for label, extra in variants.items():
            cfg = TrainConfig(epochs=args.epochs, seed=args.seed, progress=False, **extra)
            curves[label], info = learning_curve(
                trials, args.hand, cfg, sizes=tuple(args.sizes), repeats=args.repeats
            )
        wall = time.perf_counter() - start

    kind = "synthetic planted-rule" if args.synthetic else ", ".join(info["sources"])
    title = f"{args.hand}: held-out accuracy vs. training trials ({kind} data)"
    plot_curve(curves, PNG, base_rate=info["base_rate"], title=title)
    (n_lo, v_lo), (n_all, v_all) = sorted(PAPER_ANCHORS.items())
    anchors = f"> {100 * v_lo:.0f} % at {n_lo} trials, {100 * v_all:.0f} % with all ({n_all})"
    largest = curves["ours (angle-shared)"][-1]
    note = (
        f"Data: {info['n_trials']} {args.hand} trials ({kind}); {info['n_train']} for training, "
        f"{info['n_holdout']} held out (one seeded split for every run). Held-out base rate "
        f"{100 * info['base_rate']:.1f} %, so a constant predictor scores "
        f"{100 * max(info['base_rate'], 1 - info['base_rate']):.1f} %. Accuracy is on the "
        "tried cell (p >= 0.5 vs. the outcome); each size is trained "
        f"{args.repeats}× on a different random subset (seeds {args.seed}..."
        f"{args.seed + args.repeats - 1}), {args.epochs} epochs, Adam 1e-3, batch 128, "
        f"lr ×0.1 at epochs 12 and 16. Paper anchors (real robot): {anchors}. "
        f"Training ours on all {largest.size} trials took {np.mean(largest.seconds):.1f} s per "
        f"run on this CPU; all curves {wall:.0f} s. Plot: `bench/{PNG.name}`."
    )
    if args.synthetic:
        note += (
            " **Synthetic data**: a planted rule on random smooth representations, not "
            "simulator or robot trials; it checks the training code learns what the input "
            "carries, and says nothing about the paper's numbers. Rerun with `--trials` on "
            "`multigrasp sim collect` output."
        )
    rows = [[label, *row] for label, pts in curves.items() for row in curve_rows(pts)]
    body = (
        table(["model", *CURVE_HEADER], rows) + "\n\n" + note + f"\n\n![learning curve]({PNG.name})"
    )
    write_section("learning_curve", body)


if __name__ == "__main__":
    main()
