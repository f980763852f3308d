"""Closed-loop success with at most 1000 trials against the shipped 4500 (issue 5's moonshot:
reach with <= 1000 trials what the paper reached with 4500).

Trains, into a temporary folder and with the shipped model's recipe (raw-point input, hidden
width), on the shipped exploration store (``--trials``):

* 1000: ``--limit 1000``, a seeded random 1000 of its 4500 training trials (seeds 0 and 1:
  the subset and the initialisation both change);
* 1000, rotate 4: the same trials with ``--rotate 4`` (each step turns every trial's
  neighbourhood about its approach axis by up to ±60°, the tried angle with it);
* 4500, rotate 4: all training trials with the same augmentation;

and runs ``multigrasp sim bench --policy model`` with each and with the shipped model on the
plates of ``bench/sim_success.py`` (30 mixed and 15 adversarial builtin plates, seed 0) and
of ``bench/sim_folder.py`` (its folders A and B, 30 plates each, seed 5). Writes the
``few_trials`` section of bench/RESULTS.md.

Usage: python bench/few_trials.py [--trials models/data/inspire-explore.db] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import table, write_section  # noqa: E402
from sim_folder import folder_a, folder_b, write_folder  # noqa: E402
from sim_success import ROOT, SHIPPED, _train  # noqa: E402

from multigrasp.sim.bench import bench  # noqa: E402

#: (label, train options); None: the shipped checkpoint.
VARIANTS = [
    ("shipped (4500)", None),
    ("1000, seed 0", ["--limit", "1000", "--seed", "0"]),
    ("1000, seed 1", ["--limit", "1000", "--seed", "1"]),
    ("1000, rotate 4, seed 0", ["--limit", "1000", "--seed", "0", "--rotate", "4"]),
    ("1000, rotate 4, seed 1", ["--limit", "1000", "--seed", "1", "--rotate", "4"]),
    ("4500, rotate 4", ["--seed", "0", "--rotate", "4"]),
]


def _sets(tmp: Path) -> list[tuple[str, dict]]:
    """(label, sim bench keyword arguments) of the four plate sets; writes the folders."""
    sets = [
        ("mixed", {"scenes": 30, "seed": 0}),
        ("adversarial", {"scenes": 15, "seed": 0, "categories": ("adversarial",)}),
    ]
    for label, meshes in (("A", folder_a()), ("B", folder_b())):
        folder = write_folder(meshes, tmp / f"folder-{label}")
        sets.append((f"folder {label}", {"scenes": 30, "seed": 5, "objects": str(folder)}))
    return sets


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", default=str(ROOT / "models" / "data" / "inspire-explore.db"))
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    shipped = json.loads((SHIPPED / "inspire" / "model_card.json").read_text())
    recipe = ["--input", "points", "--hidden", str(shipped["training"]["hidden"])]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        sets = _sets(Path(tmp))
        for label, extra in VARIANTS:
            weights, card = SHIPPED, shipped
            if extra is not None:
                weights = Path(tmp) / label.replace(" ", "").replace(",", "-")
                card = _train([args.trials], weights, *recipe, *extra)
            res = [
                bench("model", workers=args.workers, weights=str(weights), **kw) for _, kw in sets
            ]
            rows.append(_row(label, card, res))
    head = ["model", "training trials", "held-out AUC", "train s"]
    head += [f"{name} success % (picked)" for name, _ in sets] + ["all four: success % (picked)"]
    body = "\n\n".join(
        [
            f"Trained on `{Path(args.trials).name}` with the shipped recipe (`--input points "
            f"--hidden {shipped['training']['hidden']}`) plus the options in the label; "
            "closed loop: `sim bench --policy model --weights ...` on the mixed and "
            "adversarial plates of `bench/sim_success.py` (seed 0) and folders A and B of "
            "`bench/sim_folder.py` (seed 5).",
            table(head, rows),
            "Success: successful trials / executed trials; picked: objects lifted off, of "
            "200 (mixed), 97 (adversarial), 193 and 193 (folders), 683 in all. Held-out AUC: "
            "on 500 held-out trials of the store, drawn by the training seed (seed 1 holds out "
            "another 500).",
        ]
    )
    write_section("few_trials", body)


def _row(label: str, card: dict, res: list[dict]) -> list:
    """One table row: the model's card numbers, then success (picks) per set and summed."""
    cells = [f"{100.0 * r['success_rate']:.1f} ({r['picked']})" for r in res]
    ok, n = sum(r["successes"] for r in res), sum(r["trials"] for r in res)
    total = f"**{100.0 * ok / max(n, 1):.1f}** ({sum(r['picked'] for r in res)})"
    train_s = card["training"]["seconds"]
    auc = f"{card['metrics']['auc']:.3f}"
    return [label, card["training_data"]["size"], auc, train_s, *cells, total]


if __name__ == "__main__":
    main()
