"""Held-out evaluation of decision models and the learning curve (the paper's Fig. "performance
of different training data on the evaluation dataset").

Every trial labels one cell (a, d, c) of its seed's A×D×C output, so evaluation is on that
cell: the predicted success probability against the outcome. Metrics:

* ``accuracy``: prediction ``p >= 0.5`` equals the outcome (the paper's evaluation-set number);
* ``balanced_accuracy``: mean of the true-positive and true-negative rates (base-rate free);
* ``auc``: ROC area of ``p`` (ties count half);
* ``base_rate``: success rate of the trials, and ``majority_accuracy`` = max(base, 1 - base),
  what a constant predictor scores;
* ``accepted_success_rate``: success rate of the trials the model accepts (``p >= 0.5``);
* ``picked_success_rate`` / ``picked``: "would we have picked it": the trials whose tried type
  is the model's best type at the tried (a, d) (the exploration policy chose a, d by antipodal
  score and the type at random, so this is the choice the model adds), and their success rate.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from multigrasp.models.decision import CARD_FILE, DecisionModel, load_checkpoint
from multigrasp.models.features import PointDecisionModel, model_inputs, needs_points
from multigrasp.models.train import (
    Dims,
    TrainConfig,
    TrainingDataError,
    TrialSet,
    default_holdout,
    fit,
    hand_dims,
    load_trials,
    split,
    subset,
)

#: Training sizes of the learning curve (the paper's 5000 trials minus 500 held out = 4500).
CURVE_SIZES = (100, 250, 500, 1000, 2000, 4500)
#: The paper's anchors: held-out success over 73 % at 500 trials, 88 % with all (4500).
PAPER_ANCHORS = {500: 0.73, 4500: 0.88}


def predict_tried(
    model: DecisionModel | PointDecisionModel, data: TrialSet, batch: int = 4096
) -> np.ndarray:
    """Success probabilities of every type at each trial's tried (a, d).

    Returns:
        (N,C) float64 probabilities; column ``data.c[i]`` of row i is the tried cell.
    """
    out = np.empty((len(data), model.num_types), np.float64)
    inputs = model_inputs(model.input, data.features, data.points)
    model.eval()
    with torch.inference_mode():
        for lo in range(0, len(data), batch):
            sl = slice(lo, lo + batch)
            logits = model(torch.from_numpy(np.ascontiguousarray(inputs[sl], np.float32)))
            rows = torch.arange(logits.shape[0])
            at = logits[rows, torch.from_numpy(data.a[sl]), torch.from_numpy(data.d[sl])]
            out[sl] = torch.sigmoid(at.double()).numpy()
    return out


def auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """ROC AUC of ``scores`` (N,) for boolean ``labels`` (N,) via average ranks; NaN when only
    one class is present."""
    labels = labels.astype(bool)
    pos, neg = int(labels.sum()), int((~labels).sum())
    if pos == 0 or neg == 0:
        return float("nan")
    order = np.argsort(scores, kind="stable")
    ranks = np.empty(len(scores), np.float64)
    ranks[order] = np.arange(1, len(scores) + 1)
    # Average the ranks of ties so equal scores count half.
    uniq, inverse = np.unique(scores, return_inverse=True)
    if len(uniq) < len(scores):
        sums = np.bincount(inverse, ranks)
        counts = np.bincount(inverse)
        ranks = (sums / counts)[inverse]
    return float((ranks[labels].sum() - pos * (pos + 1) / 2) / (pos * neg))


def metrics(probs: np.ndarray, data: TrialSet) -> dict:
    """The module docstring's metrics from :func:`predict_tried` output ``probs`` (N,C)."""
    n = len(data)
    y = data.success.astype(bool)
    rows = np.arange(n)
    p = probs[rows, data.c]
    pred = p >= 0.5
    tpr = float(pred[y].mean()) if y.any() else float("nan")
    tnr = float((~pred[~y]).mean()) if (~y).any() else float("nan")
    base = float(y.mean())
    picked = probs.argmax(axis=1) == data.c
    eps = 1e-7
    loss = -np.mean(np.where(y, np.log(np.clip(p, eps, 1)), np.log(np.clip(1 - p, eps, 1))))
    return {
        "n": n,
        "accuracy": float((pred == y).mean()),
        "balanced_accuracy": float(np.nanmean([tpr, tnr])),
        "auc": auc(p, y),
        "base_rate": base,
        "majority_accuracy": max(base, 1.0 - base),
        "loss": float(loss),
        "accepted": int(pred.sum()),
        "accepted_success_rate": float(y[pred].mean()) if pred.any() else float("nan"),
        "picked": int(picked.sum()),
        "picked_success_rate": float(y[picked].mean()) if picked.any() else float("nan"),
    }


def evaluate_model(model: DecisionModel, data: TrialSet) -> dict:
    """Metrics of ``model`` on ``data`` (NaN rendered as None so the card stays valid JSON)."""
    return {k: _json_number(v) for k, v in metrics(predict_tried(model, data), data).items()}


def _json_number(v):
    return None if isinstance(v, float) and math.isnan(v) else v


def evaluate_checkpoint(
    checkpoint: str | Path, trials: str | Path, hand: str, all_trials: bool = False
) -> dict:
    """Evaluate a saved checkpoint on a store.

    Args:
        checkpoint: folder with ``model.safetensors`` + ``model_card.json``.
        trials: SQLite trial store.
        hand: the hand (must match the card).
        all_trials: evaluate on every trial of the store (a separate evaluation store);
            otherwise on the held-out split the card records (same store, seed and size).

    Returns:
        The metrics plus ``split`` ("all" or "holdout").

    Raises:
        TrainingDataError: the store's held-out split is not the one the card was evaluated on
            (another store or changed data); pass ``all_trials`` for a separate store.
        CheckpointError: see ``load_checkpoint``.
    """
    dims = hand_dims(hand)
    model, card = load_checkpoint(
        checkpoint, hand, dims.num_angles, dims.num_depths, dims.num_types
    )
    data = load_trials(trials, hand, dims, points=needs_points(model.input))
    if all_trials:
        return {**evaluate_model(model, data), "split": "all"}
    hold = card.get("holdout") or {}
    size, seed = hold.get("size"), hold.get("seed", card.get("seed", 0))
    if not isinstance(size, int) or size < 1:
        raise TrainingDataError(f"{Path(checkpoint) / CARD_FILE} records no held-out split")
    _, hold_idx = split(len(data), size, seed)
    hold_set = data.take(hold_idx)
    if hold.get("trial_ids_sha256") not in (None, hold_set.ids_sha256()):
        raise TrainingDataError(
            f"{trials} does not reproduce the checkpoint's held-out trials (another store or "
            "changed data); evaluate on every trial with --all"
        )
    return {**evaluate_model(model, hold_set), "split": "holdout"}


@dataclass
class CurvePoint:
    """One training size of the learning curve: held-out metrics of ``repeats`` runs."""

    size: int
    accuracy: list[float]
    balanced_accuracy: list[float]
    auc: list[float]
    seconds: list[float]

    @property
    def mean(self) -> float:
        return float(np.mean(self.accuracy))

    @property
    def std(self) -> float:
        return float(np.std(self.accuracy))


def curve_sizes(n_train: int, sizes: tuple[int, ...] = CURVE_SIZES) -> list[int]:
    """The sizes ≤ ``n_train``, plus ``n_train`` itself ("all") when the largest is smaller."""
    out = [s for s in sizes if s <= n_train]
    if not out or out[-1] < n_train:
        out.append(n_train)
    return out


def learning_curve(
    trials: str | Path,
    hand: str,
    cfg: TrainConfig | None = None,
    sizes: tuple[int, ...] = CURVE_SIZES,
    repeats: int = 3,
    holdout: int | None = None,
) -> tuple[list[CurvePoint], dict]:
    """Held-out accuracy against training size: ``repeats`` random subsets per size.

    One held-out split (``cfg.seed``) serves every run; run r of size n trains on the seeded
    subset (seed ``cfg.seed + r``) with init and shuffles seeded the same way.

    Returns:
        (points, info) with info: ``n_trials``, ``n_train``, ``n_holdout``, ``base_rate``
        (held-out), ``train_base_rate``.
    """
    cfg = cfg or TrainConfig(progress=False)
    dims: Dims = hand_dims(hand)
    data = load_trials(trials, hand, dims, points=needs_points(cfg.input))
    n_hold = default_holdout(len(data)) if holdout is None else holdout
    train_idx, hold_idx = split(len(data), n_hold, cfg.seed)
    hold_set = data.take(hold_idx)
    points = []
    for size in curve_sizes(len(train_idx), sizes):
        pt = CurvePoint(size, [], [], [], [])
        for r in range(repeats):
            run_cfg = TrainConfig(**{**cfg.__dict__, "seed": cfg.seed + r})
            res = fit(data.take(subset(train_idx, size, run_cfg.seed)), dims, run_cfg)
            m = metrics(predict_tried(res.model, hold_set), hold_set)
            pt.accuracy.append(m["accuracy"])
            pt.balanced_accuracy.append(m["balanced_accuracy"])
            pt.auc.append(m["auc"])
            pt.seconds.append(res.seconds)
        points.append(pt)
    info = {
        "n_trials": len(data),
        "n_train": len(train_idx),
        "n_holdout": len(hold_set),
        "base_rate": hold_set.base_rate(),
        "train_base_rate": data.take(train_idx).base_rate(),
        "sources": sorted(set(_sources(trials, hand))),
    }
    return points, info


def _sources(trials: str | Path, hand: str) -> list[str]:
    from multigrasp.trials import open_store

    with open_store(trials) as store:
        return store.read(hand).source.tolist()


CURVE_HEADER = [
    "training trials",
    "runs",
    "held-out accuracy % (mean ± std)",
    "balanced accuracy %",
    "AUC",
    "train s / run",
]


def curve_rows(points: list[CurvePoint]) -> list[list]:
    """Rows for :data:`CURVE_HEADER` (percentages as strings so the table keeps ±)."""
    return [
        [
            p.size,
            len(p.accuracy),
            f"{100 * p.mean:.1f} ± {100 * p.std:.1f}",
            f"{100 * np.mean(p.balanced_accuracy):.1f}",
            f"{np.nanmean(p.auc):.3f}",
            f"{np.mean(p.seconds):.2f}",
        ]
        for p in points
    ]


def markdown_table(header: list[str], rows: list[list]) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(str(v) for v in r) + " |" for r in rows])


def plot_curve(
    points: list[CurvePoint] | dict[str, list[CurvePoint]],
    path: str | Path,
    base_rate: float | None = None,
    anchors: dict[int, float] | None = None,
    title: str = "Decision model: held-out accuracy vs. training trials",
) -> Path:
    """Write the learning curve(s) (mean ± std, log x) with the paper's anchors as a PNG;
    ``points`` is one curve or {label: curve}."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    anchors = PAPER_ANCHORS if anchors is None else anchors
    fig, ax = plt.subplots(figsize=(6.5, 4), dpi=120)
    series = points if isinstance(points, dict) else {"ours": points}
    for label, pts in series.items():
        ax.errorbar(
            [p.size for p in pts], [100 * p.mean for p in pts], yerr=[100 * p.std for p in pts],
            marker="o", capsize=3, label=f"{label} (mean ± std of runs)",
        )  # fmt: skip
    if anchors:
        ax.scatter(
            list(anchors), [100 * v for v in anchors.values()],
            marker="*", s=120, color="tab:red", zorder=3, label="paper (real robot)",
        )  # fmt: skip
    if base_rate is not None and not math.isnan(base_rate):
        majority = 100 * max(base_rate, 1 - base_rate)
        ax.axhline(majority, ls="--", color="gray", label=f"constant predictor ({majority:.0f} %)")
    ax.set_xscale("log")
    ax.set_xlabel("training trials")
    ax.set_ylabel("held-out accuracy on the tried cell (%)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    # below the axes: with five curves and the anchors no corner inside is free
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def format_metrics(m: dict) -> str:
    """One human line per metric group (CLI output)."""

    def pct(v):
        return "n/a" if v is None else f"{100 * v:.1f} %"

    auc_v = m.get("auc")
    auc_s = "n/a" if auc_v is None else f"{auc_v:.3f}"
    return (
        f"{m['n']} trials ({m.get('split', 'held-out')}): accuracy {pct(m['accuracy'])}, "
        f"balanced {pct(m['balanced_accuracy'])}, AUC {auc_s}, "
        f"base rate {pct(m['base_rate'])}; accepted {m['accepted']} at "
        f"{pct(m['accepted_success_rate'])} success; picked {m['picked']} at "
        f"{pct(m['picked_success_rate'])} success"
    )


def dumps(m: dict) -> str:
    """JSON of a metrics dict (NaN → null)."""
    return json.dumps({k: _json_number(v) for k, v in m.items()}, indent=2, sort_keys=True)
