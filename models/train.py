"""Training of the decision model from the trial store (the paper's; docs/design.md §7, §12).

A hand's trials are read from the SQLite store, sorted by ``trial_id`` (so the split does not
depend on insertion order), and split by a seeded permutation into a held-out evaluation set
(500 trials, or 10 % when fewer than 1000 are stored, as in the paper) and the training set.
``limit`` trains on a seeded random subset of the training set (the learning curve).

The model is fitted with Adam, batch 128, 20 epochs, step learning-rate decay (×0.1 after
epochs 12 and 16) and masked binary cross-entropy on the one tried cell per trial. Everything
random (init, split, subset, shuffles) derives from ``seed``, and deterministic algorithms are
on during the fit, so the same seed, data and thread count give bit-identical weights.
"""

from __future__ import annotations

import hashlib
import shlex
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field, model_validator

from multigrasp.errors import MultigraspError
from multigrasp.models.decision import masked_bce, model_class, save_checkpoint
from multigrasp.models.features import model_inputs, needs_points, rotated_inputs

#: Held-out trials when the store is large enough (the paper: 500 of 5000).
DEFAULT_HOLDOUT = 500
#: Below this many trials the held-out set is 10 % instead of DEFAULT_HOLDOUT.
SMALL_STORE = 1000


class TrainingDataError(MultigraspError):
    """The trial store cannot train this hand's model: no trials, or A/D/C that do not match."""

    code = "training_data"
    status = 422


class TrainConfig(BaseModel):
    """Hyper-parameters of one fit (defaults: the paper's), declared once: the
    ``multigrasp train`` flags and their help are derived from these fields
    (``multigrasp.cli_options``).

    ``rotate`` augments: each step turns every trial of the batch about its approach axis by
    k angle steps, k uniform in [-rotate, rotate] (0 where the tried angle would leave
    [0, A)), and the tried angle moves with it (:func:`~multigrasp.models.features.
    rotated_inputs`). Small turns only: gravity and the camera's view are not turned with the
    points, and on the simulator's trials ±4 steps (±60°) raised the held-out AUC most.
    """

    model_config = ConfigDict(extra="forbid", frozen=False)

    epochs: int = Field(20, ge=1, description="passes over the training set")
    batch_size: int = Field(128, ge=1, description="trials per step (Z in the paper)")
    lr: float = Field(1e-3, gt=0, description="initial Adam learning rate")
    milestones: tuple[int, ...] = Field(
        (12, 16), description="epochs after which the learning rate is multiplied by gamma"
    )
    gamma: float = Field(0.1, gt=0, le=1, description="step decay factor of the learning rate")
    hidden: int = Field(256, ge=1, description="hidden layer width")
    weight_decay: float = Field(0.0, ge=0, description="Adam L2 penalty (0 in the paper)")
    input: Literal["representation", "points", "both"] = Field(
        "representation",
        description="what the model reads: the representation (the paper's), raw "
        "neighbourhoods (the ablation: a small PointNet in front of the same model), or both "
        "side by side",
    )
    angle_shared: bool = Field(
        False,
        description="one set of weights for every angle (the representation is circular); "
        "representation input only",
    )
    rotate: int = Field(
        0,
        ge=0,
        description="augment: turn each trial about its approach axis by up to K "
        "angle steps (0: off)",
    )
    seed: int = Field(0, description="seeds the split, the subset, the init and the order")
    progress: bool = Field(True, description="show a progress bar with the running loss")

    @model_validator(mode="after")
    def _angle_shared_needs_representation(self) -> TrainConfig:
        if self.angle_shared and self.input != "representation":
            raise ValueError(
                "angle_shared needs input 'representation' (--angle-shared needs --input "
                "representation)"
            )
        return self


@dataclass
class TrialSet:
    """Trials as training arrays, sorted by trial id.

    features (N,A,D,2) float32 (scores in [0,1], widths / max_width); a, d, c (N,) int64 tried
    cell; success (N,) bool; trial_id (N,) str; points (N,K,3) float32 the seeds' raw
    neighbourhoods (``models.features``), None unless loaded for the ablation.
    """

    features: np.ndarray
    a: np.ndarray
    d: np.ndarray
    c: np.ndarray
    success: np.ndarray
    trial_id: np.ndarray
    points: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.a)

    def take(self, idx: np.ndarray) -> TrialSet:
        """The trials at ``idx`` (int array), in that order."""
        return TrialSet(
            *(
                None if getattr(self, k) is None else getattr(self, k)[idx]
                for k in self.__dataclass_fields__
            )
        )

    @staticmethod
    def concatenate(parts: list[TrialSet]) -> TrialSet:
        """The trials of ``parts`` one after another (points only if the first has them)."""
        return TrialSet(
            *(
                None
                if getattr(parts[0], k) is None
                else np.concatenate([getattr(t, k) for t in parts])
                for k in TrialSet.__dataclass_fields__
            )
        )

    def sha256(self) -> str:
        """Content hash: features bytes + tried cells + labels, in order."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.features, "<f4").tobytes())
        for arr in (self.a, self.d, self.c):
            h.update(np.ascontiguousarray(arr, "<i8").tobytes())
        h.update(np.ascontiguousarray(self.success, np.uint8).tobytes())
        if self.points is not None:
            h.update(np.ascontiguousarray(self.points, "<f4").tobytes())
        return h.hexdigest()

    def ids_sha256(self) -> str:
        """Hash of the sorted trial ids (which trials, independent of their content)."""
        return hashlib.sha256("\n".join(sorted(self.trial_id.tolist())).encode()).hexdigest()

    def base_rate(self) -> float:
        """Fraction of successful trials (NaN when empty)."""
        return float(self.success.mean()) if len(self) else float("nan")


@dataclass(frozen=True)
class Dims:
    """The decision model's shape for a hand: A angles, D depths, C grasp types."""

    num_angles: int
    num_depths: int
    num_types: int


def hand_dims(hand: str) -> Dims:
    """A, D of the planner's representation and C of the shipped hand ``hand``.

    These are what :class:`~multigrasp.planning.planner.Planner` passes to ``load_checkpoint``,
    so a model trained with them loads in the planner.

    Raises:
        UnknownHandError: ``hand`` is not a shipped profile.
    """
    from multigrasp.hands.hand import get_hand
    from multigrasp.models.representation.analytic import AnalyticRepresentation

    rep = AnalyticRepresentation()
    return Dims(rep.num_angles, len(rep.depths), len(get_hand(hand).grasp_types))


def load_trials(
    path: str | Path | Sequence[str | Path], hand: str, dims: Dims, points: bool = False
) -> TrialSet:
    """Every trial of ``hand`` in the store at ``path`` (or in several stores, e.g. the
    exploration set and an on-policy set), sorted by trial id, validated; with ``points`` also
    each trial's stored raw neighbourhood (the ablation's input).

    Raises:
        TrainingDataError: no store file, no trials for the hand, features / indices that
            do not fit ``dims``, or one trial id in two stores.
    """
    if not isinstance(path, (str, Path)):
        parts = [load_trials(p, hand, dims, points) for p in path]
        if not parts:
            raise TrainingDataError("no trial store given")
        cat = TrialSet.concatenate(parts)
        if len(np.unique(cat.trial_id)) != len(cat):
            raise TrainingDataError("the trial stores share trial ids (the same run twice?)")
        return cat.take(np.argsort(cat.trial_id, kind="stable"))
    return _load_store(path, hand, dims, points)


def _load_store(target: str | Path, hand: str, dims: Dims, points: bool) -> TrialSet:
    from multigrasp.trials import describe, is_url, open_store

    # A database URL (postgresql://...) is read as it is; a path must name an existing file.
    path = target if is_url(target) else Path(target)
    if not is_url(path) and not path.is_file():
        raise TrainingDataError(f"no trial store at {path}")
    path = describe(path)  # messages never show a URL's password
    with open_store(target) as store:
        if store.count(hand) == 0:
            found = ", ".join(store.hands()) or "none"
            raise TrainingDataError(
                f"{path} has no trials for hand {hand!r} (hands with trials: {found})"
            )
        try:
            raw = store.read(hand)
        except ValueError as exc:  # mixed A/D within one hand
            raise TrainingDataError(f"{path}: {exc}") from exc
    A, D = raw.features.shape[1:3]
    if (A, D) != (dims.num_angles, dims.num_depths):
        raise TrainingDataError(
            f"{path}: {hand} trials have A×D = {A}×{D}, the decision model expects "
            f"{dims.num_angles}×{dims.num_depths}"
        )
    for name, arr, bound in (("angle", raw.a, A), ("depth", raw.d, D), ("type", raw.c, None)):
        bound = dims.num_types if bound is None else bound
        if arr.min() < 0 or arr.max() >= bound:
            raise TrainingDataError(
                f"{path}: {hand} trials have {name} indices outside [0, {bound})"
            )
    if not np.isfinite(raw.features).all():
        raise TrainingDataError(f"{path}: {hand} trials have non-finite features")
    nbr = _neighbourhoods(path, hand, raw.metadata) if points else None
    order = np.argsort(raw.trial_id, kind="stable")
    return TrialSet(raw.features, raw.a, raw.d, raw.c, raw.success, raw.trial_id, nbr).take(order)


def _neighbourhoods(path: Path, hand: str, metadata: np.ndarray) -> np.ndarray:
    """(N,K,3) the neighbourhood blobs of the trials' metadata (JSON strings)."""
    import json

    from multigrasp.models.features import unpack_neighbourhood

    out = []
    for text in metadata:
        blob = json.loads(text or "{}").get("neighbourhood")
        if not blob:
            raise TrainingDataError(
                f"{path}: a {hand} trial has no stored neighbourhood (collect with this "
                "version's `sim collect` to train the points ablation)"
            )
        out.append(unpack_neighbourhood(blob))
    if len({a.shape for a in out}) > 1:
        raise TrainingDataError(f"{path}: {hand} trials mix neighbourhood sizes")
    return np.stack(out)


def default_holdout(n: int) -> int:
    """Held-out size for ``n`` trials: 500, or 10 % (at least 1) below 1000 trials."""
    return DEFAULT_HOLDOUT if n >= SMALL_STORE else max(1, n // 10)


def split(n: int, holdout: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded split of ``range(n)`` into (train, held-out) index arrays (each sorted).

    Raises:
        TrainingDataError: ``holdout`` leaves no training trial or is negative.
    """
    if not 0 <= holdout < n:
        raise TrainingDataError(f"holdout {holdout} must be in [0, {n}) for {n} trials")
    # A stream of its own, so the split is the same whatever else the seed drives.
    perm = np.random.default_rng([seed, 0x5B17]).permutation(n)
    return np.sort(perm[holdout:]), np.sort(perm[:holdout])


def subset(idx: np.ndarray, limit: int | None, seed: int) -> np.ndarray:
    """A seeded random ``limit`` of ``idx`` (sorted); all of ``idx`` when ``limit`` is None.

    Raises:
        TrainingDataError: ``limit`` exceeds the available trials or is < 1.
    """
    if limit is None:
        return idx
    if not 1 <= limit <= len(idx):
        raise TrainingDataError(f"--limit {limit} must be in [1, {len(idx)}] training trials")
    return np.sort(np.random.default_rng([seed, 0x11A1]).choice(idx, limit, replace=False))


@contextmanager
def _deterministic(seed: int) -> Iterator[torch.Generator]:
    """Seeded torch state and deterministic algorithms, restored afterwards (the planner and
    tests share the process). Yields a generator for the shuffles."""
    was = torch.are_deterministic_algorithms_enabled()
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        torch.use_deterministic_algorithms(True)
        try:
            yield torch.Generator().manual_seed(seed + 1)
        finally:
            torch.use_deterministic_algorithms(was)


@dataclass
class FitResult:
    """What :func:`fit` returns: the model (eval mode), per-epoch mean training loss and time."""

    model: torch.nn.Module  # DecisionModel, or the ablation's PointDecisionModel
    epoch_loss: list[float] = field(default_factory=list)
    seconds: float = 0.0


def fit(data: TrialSet, dims: Dims, cfg: TrainConfig) -> FitResult:
    """Train a fresh :class:`DecisionModel` on ``data``.

    Args:
        data: training trials (N ≥ 1).
        dims: A, D, C of the model.
        cfg: hyper-parameters and seed.

    Returns:
        The fitted model in eval mode with its loss history and wall time (s).
    """
    start = time.perf_counter()
    try:
        inputs = model_inputs(cfg.input, data.features, data.points)
    except ValueError as exc:
        raise TrainingDataError(f"{exc}: load the trials with points=True") from None
    feats = torch.from_numpy(np.ascontiguousarray(inputs, np.float32))
    a, d, c = (torch.from_numpy(x.astype(np.int64)) for x in (data.a, data.d, data.c))
    y = torch.from_numpy(data.success.astype(np.float32))
    n = len(data)
    steps = -(-n // cfg.batch_size)
    history: list[float] = []
    with _deterministic(cfg.seed) as gen:
        model = model_class(cfg.input)(
            dims.num_angles, dims.num_depths, dims.num_types, cfg.hidden, cfg.angle_shared
        )
        opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        sched = torch.optim.lr_scheduler.MultiStepLR(opt, list(cfg.milestones), cfg.gamma)
        model.train()
        with _progress(cfg.epochs * steps, cfg.progress) as bar:
            for epoch in range(cfg.epochs):
                perm = torch.randperm(n, generator=gen)
                total = 0.0
                for lo in range(0, n, cfg.batch_size):
                    b = perm[lo : lo + cfg.batch_size]
                    x, tried = feats[b], a[b]
                    if cfg.rotate:
                        x, tried = _turned(cfg.input, x, tried, cfg.rotate, dims, gen)
                    loss = masked_bce(model(x), tried, d[b], c[b], y[b])
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    opt.step()
                    total += loss.item() * len(b)
                    bar.update(1)
                history.append(total / n)
                bar.set_postfix(
                    epoch=epoch + 1, loss=f"{history[-1]:.4f}", lr=sched.get_last_lr()[0]
                )
                sched.step()
    model.eval()
    return FitResult(model, history, time.perf_counter() - start)


def _turned(
    kind: str, x: torch.Tensor, tried: torch.Tensor, steps: int, dims: Dims, gen: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """The batch ``x`` turned by up to ``steps`` angle steps each way (``TrainConfig.rotate``),
    and its tried angles (B,) moved with it."""
    shift = torch.randint(-steps, steps + 1, tried.shape, generator=gen)
    shift = torch.where((tried + shift >= 0) & (tried + shift < dims.num_angles), shift, 0)
    return rotated_inputs(kind, x, shift, dims.num_angles, dims.num_depths), tried + shift


@contextmanager
def _progress(total: int, enabled: bool):
    from tqdm import tqdm

    bar = tqdm(total=total, desc="train", unit="step", disable=not enabled, leave=False)
    try:
        yield bar
    finally:
        bar.close()


@dataclass
class TrainReport:
    """What :func:`train` did: the card it wrote (or would write) and the fit."""

    card: dict
    fit: FitResult
    out: Path | None


def train(
    trials: str | Path | Sequence[str | Path],
    hand: str,
    cfg: TrainConfig,
    out: str | Path | None,
    holdout: int | None = None,
    limit: int | None = None,
    command: str | None = None,
) -> TrainReport:
    """Read, split, fit, evaluate on the held-out trials, and write the checkpoint.

    Args:
        trials: SQLite trial store path, or several (their trials pooled, then split).
        hand: shipped hand profile name.
        cfg: hyper-parameters (``cfg.seed`` also fixes the split and the ``limit`` subset).
        out: checkpoint directory (``model.safetensors`` + ``model_card.json``); None: no write.
        holdout: held-out trials; None → :func:`default_holdout`.
        limit: train on a seeded random subset of this many training trials.
        command: the command line recorded in the card.

    Returns:
        TrainReport with the model card (training data hash/size, held-out metrics, ...).
    """
    from multigrasp.models.evaluate import evaluate_model

    dims = hand_dims(hand)
    data = load_trials(trials, hand, dims, points=needs_points(cfg.input))
    n_hold = default_holdout(len(data)) if holdout is None else holdout
    train_idx, hold_idx = split(len(data), n_hold, cfg.seed)
    train_idx = subset(train_idx, limit, cfg.seed)
    train_set, hold_set = data.take(train_idx), data.take(hold_idx)
    result = fit(train_set, dims, cfg)
    metrics = evaluate_model(result.model, hold_set) if len(hold_set) else {}
    card = {
        "hand": hand,
        "representation": "analytic-v1",
        "training_data": {
            "store": _stores(trials),
            "size": len(train_set),
            "sha256": train_set.sha256(),
            "trial_ids_sha256": train_set.ids_sha256(),
            "base_rate": train_set.base_rate(),
            "store_trials": len(data),
            "limit": limit,
        },
        "holdout": {
            "size": len(hold_set),
            "sha256": hold_set.sha256(),
            "trial_ids_sha256": hold_set.ids_sha256(),
            "seed": cfg.seed,
        },
        "metrics": metrics,
        "training": {
            **{k: v for k, v in cfg.model_dump().items() if k != "progress"},
            "milestones": list(cfg.milestones),
            "optimizer": "adam",
            "loss": "masked_bce",
            "final_loss": result.epoch_loss[-1] if result.epoch_loss else None,
            "seconds": round(result.seconds, 3),
            "torch": torch.__version__,
            "torch_threads": torch.get_num_threads(),
        },
        "seed": cfg.seed,
        "epochs": cfg.epochs,
        "command": command or _command(trials, hand, cfg, out, holdout, limit),
    }
    written = save_checkpoint(result.model, out, card) if out is not None else None
    return TrainReport(card, result, written)


def _stores(trials) -> str | list[str]:
    """The card's ``store``: one path, or the list of pooled stores."""
    if isinstance(trials, (str, Path)):
        return Path(trials).as_posix()
    return [Path(t).as_posix() for t in trials]


def _command(trials, hand, cfg: TrainConfig, out, holdout, limit) -> str:
    """The equivalent ``multigrasp train`` command line (every option explicit)."""
    stores = _stores(trials)
    stores = [stores] if isinstance(stores, str) else stores
    argv = ["multigrasp", "train", "--trials", *stores, "--hand", hand]
    argv += ["--epochs", str(cfg.epochs), "--batch", str(cfg.batch_size), "--lr", str(cfg.lr)]
    argv += ["--hidden", str(cfg.hidden), "--seed", str(cfg.seed)]
    argv += ["--milestones", *map(str, cfg.milestones)]
    if cfg.weight_decay:
        argv += ["--weight-decay", str(cfg.weight_decay)]
    if cfg.input != "representation":
        argv += ["--input", cfg.input]
    if cfg.angle_shared:
        argv += ["--angle-shared"]
    if cfg.rotate:
        argv += ["--rotate", str(cfg.rotate)]
    if holdout is not None:
        argv += ["--holdout", str(holdout)]
    if limit is not None:
        argv += ["--limit", str(limit)]
    if out is not None:
        argv += ["--out", str(out)]
    return shlex.join(argv)


def write_synthetic_trials(
    path: str | Path,
    n: int,
    hand: str = "inspire",
    seed: int = 0,
    noise: float = 0.1,
    num_types: int | None = None,
) -> float:
    """Write ``n`` synthetic trials with a planted, learnable success rule (tests, benches).

    Each seed gets a latent antipodal quality and width, and its A×D×2 features vary smoothly
    around them (as real representations do across angles and depths). As in the paper's
    collection, the tried (a, d) is the seed's best antipodal cell and the type is random; the
    grasp succeeds when the tried cell's score is high enough and its width suits the type
    (each type prefers a width in [0.15, 0.85]); then ``noise`` of the labels are flipped.
    This is no substitute for simulator or robot data: it checks that training learns what
    the input carries.

    Args:
        path: SQLite store (created; appended to if it exists).
        n: trials to write.
        hand: the hand (its A, D, C come from :func:`hand_dims`).
        seed: everything random derives from it.
        noise: fraction of labels flipped (caps the achievable accuracy at 1 - noise).
        num_types: try only the first this many types (fewer cells: learnable from fewer
            trials, for fast tests); None tries all C.

    Returns:
        The success rate of the written trials.
    """
    from multigrasp.trials import Trial, TrialStore

    dims = hand_dims(hand)
    A, D, C = dims.num_angles, dims.num_depths, dims.num_types
    rng = np.random.default_rng(seed)
    quality, width = rng.uniform(0, 1, (n, 1, 1)), rng.uniform(0.1, 0.9, (n, 1, 1))
    phase = rng.uniform(0, 2 * np.pi, (n, 1, 1))
    angle = 2 * np.pi * np.arange(A)[None, :, None] / A
    depth = np.arange(D)[None, None, :] / max(D - 1, 1)
    deeper = rng.uniform(0, 0.1, (n, 1, 1))  # how much the score drops with depth
    noise_s, noise_w = rng.normal(0, 0.05, (n, A, D)), rng.normal(0, 0.03, (n, A, D))
    scores = quality + 0.15 * np.cos(angle + phase) - deeper * depth + noise_s
    widths = width * (1 + 0.1 * depth) + noise_w
    feats = np.clip(np.stack([scores, widths], -1), 0, 1).astype(np.float32)
    best = feats[..., 0].reshape(n, -1).argmax(axis=1)
    a, d = best // D, best % D
    c = rng.integers(0, num_types or C, n)
    prefer = np.linspace(0.15, 0.85, C)[np.random.default_rng(seed + 1).permutation(C)]
    cell = feats[np.arange(n), a, d]
    ok = (cell[:, 0] > 0.4) & (np.abs(cell[:, 1] - prefer[c]) < 0.45)
    success = ok ^ (rng.uniform(0, 1, n) < noise)
    with TrialStore(path) as store:
        for i in range(n):
            store.insert(
                Trial(
                    hand=hand,
                    representation=feats[i],
                    angle_index=int(a[i]),
                    depth_index=int(d[i]),
                    grasp_type_index=int(c[i]),
                    success=bool(success[i]),
                    source="synthetic",
                    trial_id=f"syn-{hand}-s{seed}-{i:06d}",
                    metadata={"synthetic": True, "seed": seed},
                )
            )
    return float(success.mean())
