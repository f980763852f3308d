"""Decision model: a seed's circular antipodal representation → logits per (angle, depth, type).

docs/design.md §7, the paper's decision model: seven fully connected layers with one skip
connection, input A×D×2 (scores, widths / max_width), output logits A×D×C for the hand's C grasp
types.
Trained with binary cross-entropy on the one tried cell per trial; every other cell is masked.

``angle_shared`` (ours, not the paper's): the representation is circular, so turning the grasp
by one angle step is rolling the A axis by one. The shared model computes the D×C logits of
angle a from the features rolled so that a comes first, with one set of weights for every angle:
each trial then teaches all A angles instead of one, which is what a few hundred trials need.
Rolling past the last angle swaps the grasp's sides, and the parallel grasp's scores and widths
are the same from both sides, so the rolled input is exactly the representation as seen from
the turned grasp.
Checkpoints are ``model.safetensors`` + ``model_card.json``; loading never unpickles.
"""

from __future__ import annotations

import json
import math
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from multigrasp.errors import CheckpointError

WEIGHTS_FILE = "model.safetensors"
#: Shipped checkpoints live in models/weights/<hand>/.
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
CARD_FILE = "model_card.json"
#: A forward pass gets a second worker thread only with at least this many seeds per worker.
MIN_ROWS_PER_WORKER = 64
_REQUIRED_CARD = ("hand", "num_angles", "num_depths", "num_types", "hidden")


class DecisionModel(nn.Module):
    """Seven linear layers (six hidden of width ``hidden`` + output) with ReLU and one skip.

    The skip adds the first hidden state to the fifth layer's output before its ReLU, so the
    raw representation features reach the head through a short path.

    Args:
        num_angles: A.
        num_depths: D.
        num_types: C grasp types of the hand.
        hidden: width of the hidden layers.
        angle_shared: one set of weights for every angle (see the module docstring).
        in_channels: values per (angle, depth) cell of the input: 2 (score, width) for the
            representation; 4 when a learnt point embedding rides along (``input="both"``).
    """

    num_layers = 7
    input = "representation"  # what it reads: the (A,D,2) representation features

    def __init__(
        self,
        num_angles: int,
        num_depths: int,
        num_types: int,
        hidden: int = 256,
        angle_shared: bool = False,
        in_channels: int = 2,
    ):
        super().__init__()
        self.num_angles, self.num_depths, self.num_types = num_angles, num_depths, num_types
        self.hidden = hidden
        self.angle_shared = bool(angle_shared)
        dims = [num_angles * num_depths * in_channels] + [hidden] * 6
        pairs = zip(dims[:-1], dims[1:], strict=True)
        self.hidden_layers = nn.ModuleList(nn.Linear(i, o) for i, o in pairs)
        out_angles = 1 if self.angle_shared else num_angles
        self.head = nn.Linear(hidden, out_angles * num_depths * num_types)
        # roll[a] lists the angle indices in the order angle a sees them (a first)
        roll = (torch.arange(num_angles)[:, None] + torch.arange(num_angles)[None]) % num_angles
        self.register_buffer("_roll", roll, persistent=False)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Logits for every cell.

        Args:
            features: (B,A,D,in_channels) float32: scores in [0,1], widths / max_width
                (and, with 4 channels, the point embedding).

        Returns:
            (B,A,D,C) float32 logits.
        """
        b = features.shape[0]
        if self.angle_shared:
            rolled = features[:, self._roll]  # (B,A,A,D,2): row a = features seen from angle a
            logits = self._mlp(rolled.reshape(b * self.num_angles, -1))
            return logits.reshape(b, self.num_angles, self.num_depths, self.num_types)
        return self._mlp(features.reshape(b, -1)).reshape(
            b, self.num_angles, self.num_depths, self.num_types
        )

    def _mlp(self, h: torch.Tensor) -> torch.Tensor:
        skip = None
        for i, layer in enumerate(self.hidden_layers):
            h = layer(h)
            if i == 4:
                h = h + skip
            h = F.relu(h)
            if i == 0:
                skip = h
        return self.head(h)


def masked_bce(
    logits: torch.Tensor,
    angle_idx: torch.Tensor,
    depth_idx: torch.Tensor,
    type_idx: torch.Tensor,
    success: torch.Tensor,
) -> torch.Tensor:
    """Binary cross-entropy on the one tried cell per sample; other cells get no gradient.

    Args:
        logits: (B,A,D,C) float logits.
        angle_idx, depth_idx, type_idx: (B,) int64 indices of the tried cell.
        success: (B,) float or bool outcome (1 = the object stayed in the hand).

    Returns:
        Scalar mean loss over the batch.
    """
    rows = torch.arange(logits.shape[0], device=logits.device)
    tried = logits[rows, angle_idx.long(), depth_idx.long(), type_idx.long()]
    return F.binary_cross_entropy_with_logits(tried, success.to(tried.dtype))


def _card_int(card: dict, key: str, directory: Path) -> int:
    value = card.get(key)
    if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
        raise CheckpointError(f"model card in {directory} has an invalid {key!r}: {value!r}")
    return value


def save_checkpoint(model: nn.Module, directory: str | Path, card: dict) -> Path:
    """Write ``model.safetensors`` and ``model_card.json`` into ``directory``.

    Args:
        model: the trained model (a DecisionModel, or the ablation's PointDecisionModel).
        directory: created if missing.
        card: at least ``hand``; typically training data hash/size, metrics and the command.
            A, D, C and ``hidden`` are taken from the model; ``created`` is added if absent.

    Returns:
        The directory path.
    """
    if not card.get("hand"):
        raise ValueError("the model card must name the hand")
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    full = dict(card)
    full.update(
        num_angles=model.num_angles,
        num_depths=model.num_depths,
        num_types=model.num_types,
        hidden=model.hidden,
        input=model.input,
        angle_shared=model.angle_shared,
    )
    full.setdefault("created", datetime.now(timezone.utc).isoformat(timespec="seconds"))
    tensors = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    save_file(tensors, str(out / WEIGHTS_FILE), metadata={"hand": str(full["hand"])})
    (out / CARD_FILE).write_text(json.dumps(full, indent=2, sort_keys=True) + "\n")
    return out


def load_checkpoint(
    directory: str | Path, hand: str, num_angles: int, num_depths: int, num_types: int
) -> tuple[DecisionModel, dict]:
    """Load a decision model saved by :func:`save_checkpoint` (safetensors only, no pickle).

    Args:
        directory: folder holding ``model.safetensors`` and ``model_card.json``.
        hand: the hand the caller plans for; the card must name the same hand.
        num_angles, num_depths, num_types: the A, D, C the caller expects.

    Returns:
        ``(model, card)`` with the model in eval mode.

    Raises:
        CheckpointError: missing directory or file, unreadable card or weights, another
            hand, or A/D/C (or weight shape) mismatch.
    """
    root = Path(directory)
    if not root.is_dir():
        raise CheckpointError(f"checkpoint directory {root} does not exist")
    card_path, weights_path = root / CARD_FILE, root / WEIGHTS_FILE
    for path in (card_path, weights_path):
        if not path.is_file():
            raise CheckpointError(f"checkpoint {root} has no {path.name}")
    try:
        card = json.loads(card_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"model card {card_path} is unreadable: {exc}") from exc
    if not isinstance(card, dict) or any(k not in card for k in _REQUIRED_CARD):
        raise CheckpointError(f"model card {card_path} lacks one of {list(_REQUIRED_CARD)}")
    if card["hand"] != hand:
        raise CheckpointError(
            f"checkpoint {root} was trained for hand {card['hand']!r}, not {hand!r}"
        )
    got = tuple(_card_int(card, k, root) for k in ("num_angles", "num_depths", "num_types"))
    if got != (num_angles, num_depths, num_types):
        raise CheckpointError(
            f"checkpoint {root} has A, D, C = {got}, expected {(num_angles, num_depths, num_types)}"
        )
    hidden = _card_int(card, "hidden", root)
    try:
        state = load_file(str(weights_path))
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"weights {weights_path} are unreadable: {exc}") from exc
    shared = card.get("angle_shared", False)
    if not isinstance(shared, bool):
        raise CheckpointError(f"model card in {root} has an invalid 'angle_shared': {shared!r}")
    try:
        cls = model_class(card.get("input", DecisionModel.input))
    except ValueError as exc:
        raise CheckpointError(f"model card in {root}: {exc}") from None
    model = cls(num_angles, num_depths, num_types, hidden, angle_shared=shared)
    expected = model.state_dict()
    if set(state) != set(expected) or any(state[k].shape != expected[k].shape for k in expected):
        raise CheckpointError(f"weights {weights_path} do not match the card's architecture")
    if not all(torch.isfinite(t).all() for t in state.values()):
        raise CheckpointError(f"weights {weights_path} contain non-finite values")
    model.load_state_dict(state)
    model.eval()
    return model, card


def model_class(kind: object) -> type[nn.Module]:
    """The model class of an ``input`` kind (a card's, or ``train --input``): the
    representation (the paper's model) or raw points (the PointNet in front of it).

    Raises:
        ValueError: any other kind.
    """
    if kind == DecisionModel.input:
        return DecisionModel
    from multigrasp.models.features import HybridDecisionModel, PointDecisionModel  # build on it

    for cls in (PointDecisionModel, HybridDecisionModel):
        if kind == cls.input:
            return cls
    raise ValueError(f"unknown input {kind!r}: 'representation', 'points' or 'both'")


class DecisionPolicy:
    """Numpy-facing inference wrapper around a loaded :class:`DecisionModel`.

    Args:
        model: the model (put in eval mode).
        card: its model card.
        name: shown in responses; defaults to ``decision-<hand>``.
        num_threads: worker threads of a forward pass (each runs torch single-threaded on a
            block of rows); None: torch's intra-op thread count. The result does not depend
            on it.
    """

    def __init__(
        self,
        model: DecisionModel,
        card: dict,
        name: str | None = None,
        num_threads: int | None = None,
    ):
        self.model = model.eval()
        self.card = card
        self.name = name or f"decision-{card.get('hand', 'unknown')}"
        self.num_threads = num_threads

    @classmethod
    def load(
        cls, directory: str | Path, hand: str, num_angles: int, num_depths: int, num_types: int
    ) -> DecisionPolicy:
        """:func:`load_checkpoint` wrapped in a policy."""
        model, card = load_checkpoint(directory, hand, num_angles, num_depths, num_types)
        return cls(model, card)

    @property
    def num_types(self) -> int:
        return self.model.num_types

    @property
    def input(self) -> str:
        """``"representation"`` (features (M,A,D,2)), ``"points"`` (neighbourhoods (M,K,3)) or
        ``"both"`` (``models.features.joint_inputs``, (M,K·3+A·D·2))."""
        return self.model.input

    def predict(
        self, features: np.ndarray, batch_size: int = 4096, needed: np.ndarray | None = None
    ) -> np.ndarray:
        """Success probabilities for every cell.

        Args:
            features: (M,A,D,2) float32 representation features, for a ``"points"`` model
                (M,K,3) seed neighbourhoods (``models.features.seed_neighbourhoods``), for a
                ``"both"`` model their ``models.features.joint_inputs``.
            batch_size: seeds per forward pass.
            needed: optional (M,A) bool, the (seed, angle) rows the caller will read; an
                angle-shared model computes only those (the others come back 0).

        Returns:
            (M,A,D,C) float32 probabilities in [0,1].
        """
        feats = np.asarray(features, dtype=np.float32)
        m = self.model
        if self.input == "points":
            if feats.ndim != 3 or feats.shape[2] != 3:
                raise ValueError(f"neighbourhoods must be (M,K,3), got {feats.shape}")
        elif self.input == "both":
            rest = feats.shape[1] - m.num_angles * m.num_depths * 2 if feats.ndim == 2 else -1
            if rest <= 0 or rest % 3:
                raise ValueError(f"joint inputs must be (M,K·3+A·D·2), got {feats.shape}")
        elif feats.ndim != 4 or feats.shape[1:] != (m.num_angles, m.num_depths, 2):
            raise ValueError(
                f"features must be (M,{m.num_angles},{m.num_depths},2), got {feats.shape}"
            )
        if needed is not None and m.angle_shared:
            return self._predict_rows(feats, np.asarray(needed, bool), batch_size)
        out = np.empty((feats.shape[0], m.num_angles, m.num_depths, m.num_types), np.float32)
        n = feats.shape[0]
        bounds = [(lo, min(lo + batch_size, n)) for lo in range(0, n, batch_size)]
        workers = self._workers(n)
        if workers > 1 and len(bounds) < workers:  # an even share per worker
            step = -(-n // workers)
            bounds = [(lo, min(lo + step, n)) for lo in range(0, n, step)]

        def forward(lo: int, hi: int) -> None:
            with torch.inference_mode():
                chunk = torch.from_numpy(np.ascontiguousarray(feats[lo:hi]))
                out[lo:hi] = torch.sigmoid(m(chunk)).numpy()

        if workers > 1:
            # Rows are independent: single-threaded workers on row blocks give the same
            # probabilities, use every core, and a core taken by another process slows one
            # worker instead of stalling an OpenMP barrier (a 2-thread forward pass took 4x
            # longer than a 1-thread one on a loaded 2-core machine).
            with ThreadPoolExecutor(
                workers, initializer=torch.set_num_threads, initargs=(1,)
            ) as pool:
                list(pool.map(lambda b: forward(*b), bounds))
        else:
            for b in bounds:
                forward(*b)
        return out

    def _workers(self, rows: int) -> int:
        """Worker threads for a forward pass over ``rows`` seeds: torch's thread count, one
        per ``MIN_ROWS_PER_WORKER`` rows at most."""
        threads = self.num_threads or torch.get_num_threads()
        return max(1, min(int(threads), rows // MIN_ROWS_PER_WORKER))

    def _predict_rows(self, feats, needed, batch_size: int) -> np.ndarray:
        """The angle-shared model on the needed (seed, angle) rows only."""
        m = self.model
        out = np.zeros((feats.shape[0], m.num_angles, m.num_depths, m.num_types), np.float32)
        seed, ang = np.nonzero(needed)
        roll = m._roll.numpy()
        step = batch_size * m.num_angles
        with torch.inference_mode():
            for lo in range(0, len(seed), step):
                s, a = seed[lo : lo + step], ang[lo : lo + step]
                rows = np.ascontiguousarray(feats[s[:, None], roll[a]].reshape(len(s), -1))
                logits = m._mlp(torch.from_numpy(rows))
                out[s, a] = torch.sigmoid(logits).numpy().reshape(len(s), m.num_depths, -1)
        return out


def parameter_count(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return int(sum(math.prod(p.shape) for p in model.parameters()))
