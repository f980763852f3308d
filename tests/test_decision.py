"""Decision model: shapes, masked loss, training signal, checkpoints (docs/design.md §7)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from multigrasp.errors import CheckpointError
from multigrasp.models.decision import (
    CARD_FILE,
    WEIGHTS_FILE,
    DecisionModel,
    DecisionPolicy,
    load_checkpoint,
    masked_bce,
    save_checkpoint,
)

A, D, C = 12, 5, 16


def _model(seed: int = 0, hidden: int = 64) -> DecisionModel:
    torch.manual_seed(seed)
    return DecisionModel(A, D, C, hidden=hidden)


def test_forward_shape_and_layers():
    model = _model()
    out = model(torch.rand(7, A, D, 2))
    assert out.shape == (7, A, D, C)
    linears = [m for m in model.modules() if isinstance(m, torch.nn.Linear)]
    assert len(linears) == 7


def test_angle_shared_model_is_equivariant_to_turning_the_grasp():
    torch.manual_seed(0)
    model = DecisionModel(A, D, C, hidden=32, angle_shared=True)
    x = torch.rand(3, A, D, 2)
    out = model(x)
    assert out.shape == (3, A, D, C)
    # rolling the representation by k angle steps rolls the logits by k
    for k in (1, 5):
        torch.testing.assert_close(model(torch.roll(x, -k, dims=1)), torch.roll(out, -k, dims=1))
    linears = [m for m in model.modules() if isinstance(m, torch.nn.Linear)]
    assert len(linears) == 7 and linears[-1].out_features == D * C
    # the policy may compute only the (seed, angle) rows a caller reads
    policy = DecisionPolicy(model, {"hand": "inspire"})
    full = policy.predict(x.numpy())
    needed = np.zeros((3, A), bool)
    needed[0, 2] = needed[2, [0, 7]] = True
    part = policy.predict(x.numpy(), needed=needed)
    np.testing.assert_allclose(part[needed], full[needed], atol=1e-6)
    assert np.all(part[~needed] == 0)


def test_angle_shared_checkpoint_round_trip(tmp_path):
    torch.manual_seed(0)
    model = DecisionModel(A, D, C, hidden=32, angle_shared=True)
    save_checkpoint(model, tmp_path, {"hand": "inspire"})
    card = json.loads((tmp_path / CARD_FILE).read_text())
    assert card["angle_shared"] is True and card["input"] == "representation"
    loaded, _ = load_checkpoint(tmp_path, "inspire", A, D, C)
    x = torch.rand(2, A, D, 2)
    assert loaded.angle_shared and torch.equal(loaded(x), model(x))
    card["input"] = "voxels"
    (tmp_path / CARD_FILE).write_text(json.dumps(card))
    with pytest.raises(CheckpointError, match="unknown input"):
        load_checkpoint(tmp_path, "inspire", A, D, C)
    card["input"] = "representation"
    card["angle_shared"] = "yes"
    (tmp_path / CARD_FILE).write_text(json.dumps(card))
    with pytest.raises(CheckpointError, match="angle_shared"):
        load_checkpoint(tmp_path, "inspire", A, D, C)


def test_untried_cells_get_zero_gradient():
    model = _model()
    logits = model(torch.rand(4, A, D, 2)).detach().requires_grad_(True)
    a, d, c = torch.tensor([0, 3, 11, 5]), torch.tensor([0, 4, 2, 2]), torch.tensor([1, 15, 0, 7])
    masked_bce(logits, a, d, c, torch.tensor([1.0, 0.0, 1.0, 0.0])).backward()
    grad = logits.grad
    tried = torch.zeros_like(grad, dtype=torch.bool)
    tried[torch.arange(4), a, d, c] = True
    assert torch.all(grad[~tried] == 0)
    assert torch.all(grad[tried] != 0)


def test_loss_falls_on_synthetic_data():
    gen = torch.Generator().manual_seed(0)
    n = 384
    feats = torch.rand(n, A, D, 2, generator=gen)
    a = torch.randint(0, A, (n,), generator=gen)
    d = torch.randint(0, D, (n,), generator=gen)
    c = torch.randint(0, C, (n,), generator=gen)
    # Success when the tried cell's antipodal score is high: learnable from the input.
    success = (feats[torch.arange(n), a, d, 0] > 0.5).float()
    model = _model(hidden=128)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    with torch.no_grad():
        first = masked_bce(model(feats), a, d, c, success).item()
    for _ in range(60):
        for lo in range(0, n, 128):
            sl = slice(lo, lo + 128)
            loss = masked_bce(model(feats[sl]), a[sl], d[sl], c[sl], success[sl])
            opt.zero_grad()
            loss.backward()
            opt.step()
    with torch.no_grad():
        last = masked_bce(model(feats), a, d, c, success).item()
    assert last < 0.6 * first


def test_checkpoint_round_trip(tmp_path):
    model = _model(hidden=32)
    card = {"hand": "inspire", "training_data": {"sha256": "ab" * 32, "size": 384}}
    save_checkpoint(model, tmp_path / "ckpt", card)
    saved = json.loads((tmp_path / "ckpt" / CARD_FILE).read_text())
    assert saved["num_angles"] == A and saved["num_types"] == C and saved["hidden"] == 32
    assert "created" in saved
    loaded, loaded_card = load_checkpoint(tmp_path / "ckpt", "inspire", A, D, C)
    assert loaded_card["hand"] == "inspire"
    x = np.random.default_rng(0).random((5, A, D, 2)).astype(np.float32)
    with torch.no_grad():
        expected = torch.sigmoid(model.eval()(torch.from_numpy(x))).numpy()
    policy = DecisionPolicy(loaded, loaded_card)
    got = policy.predict(x)
    assert got.dtype == np.float32 and got.shape == (5, A, D, C)
    np.testing.assert_array_equal(got, expected)
    assert policy.name and policy.card is loaded_card


@pytest.fixture
def saved(tmp_path):
    save_checkpoint(_model(hidden=16), tmp_path, {"hand": "inspire"})
    return tmp_path


def test_refuses_missing(tmp_path):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "nope", "inspire", A, D, C)
    with pytest.raises(CheckpointError, match="has no"):
        load_checkpoint(tmp_path, "inspire", A, D, C)
    save_checkpoint(_model(hidden=16), tmp_path / "w", {"hand": "inspire"})
    (tmp_path / "w" / WEIGHTS_FILE).unlink()
    with pytest.raises(CheckpointError, match=WEIGHTS_FILE):
        load_checkpoint(tmp_path / "w", "inspire", A, D, C)


def test_refuses_other_hand(saved):
    with pytest.raises(CheckpointError, match="parallel"):
        load_checkpoint(saved, "parallel", A, D, C)


@pytest.mark.parametrize("shape", [(A, D, 4), (8, D, C), (A, 4, C)])
def test_refuses_shape_mismatch(saved, shape):
    with pytest.raises(CheckpointError, match="A, D, C"):
        load_checkpoint(saved, "inspire", *shape)


def test_refuses_corrupt_weights(saved):
    (saved / WEIGHTS_FILE).write_bytes(b"\x00garbage" * 10)
    with pytest.raises(CheckpointError, match="unreadable"):
        load_checkpoint(saved, "inspire", A, D, C)


def test_refuses_corrupt_card(saved):
    (saved / CARD_FILE).write_text("{not json")
    with pytest.raises(CheckpointError, match="unreadable"):
        load_checkpoint(saved, "inspire", A, D, C)


def test_refuses_truncated_weights(saved):
    data = (saved / WEIGHTS_FILE).read_bytes()
    (saved / WEIGHTS_FILE).write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError):
        load_checkpoint(saved, "inspire", A, D, C)


@pytest.mark.parametrize("kind", ["representation", "points"])
def test_worker_threads_do_not_change_the_probabilities(kind):
    # A forward pass splits its rows over single-threaded workers; rows are independent.
    from multigrasp.models.decision import model_class

    torch.manual_seed(0)
    model = model_class(kind)(12, 5, 16, 64).eval()
    rng = np.random.default_rng(0)
    shape = (300, 12, 5, 2) if kind == "representation" else (300, 128, 3)
    x = rng.random(shape).astype(np.float32)
    one = DecisionPolicy(model, {"hand": "h"}, num_threads=1).predict(x)
    for threads, batch in ((2, 4096), (3, 4096), (2, 100)):
        policy = DecisionPolicy(model, {"hand": "h"}, num_threads=threads)
        assert policy._workers(len(x)) == threads
        np.testing.assert_array_equal(policy.predict(x, batch_size=batch), one)
    assert DecisionPolicy(model, {"hand": "h"}, num_threads=2)._workers(100) == 1


def test_point_encoder_pools_in_row_blocks_as_over_the_whole_batch(monkeypatch):
    from multigrasp.models import features

    torch.manual_seed(0)
    enc = features.PointFeatureEncoder(12, 5).eval()
    points = torch.randn(2 * features.POOL_ROWS + 5, 128, 3)
    with torch.inference_mode():
        blocks = enc(points)
        monkeypatch.setattr(features, "POOL_ROWS", 10**6)
        whole = enc(points)
    assert blocks.shape == (len(points), 12, 5, 2)
    torch.testing.assert_close(blocks, whole, rtol=0, atol=1e-6)
