"""Decision-model training and evaluation (docs/design.md §7): learning, determinism, card, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from multigrasp.cli import main as cli_main
from multigrasp.models.decision import CARD_FILE, load_checkpoint
from multigrasp.models.evaluate import auc, evaluate_checkpoint, learning_curve, plot_curve
from multigrasp.models.train import (
    TrainConfig,
    TrainingDataError,
    default_holdout,
    hand_dims,
    split,
    subset,
    train,
)
from multigrasp.trials import Trial, TrialStore

HAND = "inspire"
FAST = dict(epochs=20, batch_size=32, hidden=64, lr=3e-3, progress=False)


def _write_rule_store(path, n: int = 400, seed: int = 0) -> None:
    """Trials whose outcome is a simple rule of the features and the type: type 0 succeeds on
    seeds with a high antipodal score, type 1 on wide seeds (base rate about 0.5)."""
    dims = hand_dims(HAND)
    A, D = dims.num_angles, dims.num_depths
    rng = np.random.default_rng(seed)
    with TrialStore(path) as store:
        for i in range(n):
            q, w = rng.uniform(0, 1, 2)
            feats = np.empty((A, D, 2), np.float32)
            feats[..., 0] = np.clip(q + rng.normal(0, 0.02, (A, D)), 0, 1)
            feats[..., 1] = np.clip(w + rng.normal(0, 0.02, (A, D)), 0, 1)
            c = int(rng.integers(0, 2))
            store.insert(
                Trial(
                    hand=HAND,
                    representation=feats,
                    angle_index=int(rng.integers(0, 2)),
                    depth_index=0,
                    grasp_type_index=c,
                    success=bool(q > 0.5 if c == 0 else w > 0.5),
                    source="synthetic",
                    trial_id=f"rule-{i:05d}",
                )
            )


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("trials") / "trials.sqlite"
    _write_rule_store(path)
    return path


@pytest.fixture(scope="module")
def trained(store, tmp_path_factory):
    out = tmp_path_factory.mktemp("ckpt") / HAND
    return train(store, HAND, TrainConfig(seed=3, **FAST), out, holdout=100), out


def test_training_lowers_loss_and_beats_base_rate(trained):
    report, _ = trained
    loss = report.fit.epoch_loss
    assert len(loss) == FAST["epochs"] and loss[-1] < 0.5 * loss[0]
    m = report.card["metrics"]
    assert m["n"] == 100
    assert m["accuracy"] > m["majority_accuracy"] + 0.15
    assert m["accuracy"] > 0.8 and m["auc"] > 0.85


def test_card_has_documented_fields_and_checkpoint_loads(trained, store):
    report, out = trained
    dims = hand_dims(HAND)
    model, card = load_checkpoint(out, HAND, dims.num_angles, dims.num_depths, dims.num_types)
    assert card == json.loads((out / CARD_FILE).read_text())
    assert (card["hand"], card["num_angles"], card["num_depths"]) == (HAND, 12, 5)
    assert card["num_types"] == dims.num_types and card["hidden"] == FAST["hidden"]
    td = card["training_data"]
    assert td["size"] == 300 and len(td["sha256"]) == 64 and td["store_trials"] == 400
    assert card["holdout"]["size"] == 100 and card["seed"] == 3 and card["epochs"] == 20
    for key in ("accuracy", "balanced_accuracy", "auc", "base_rate", "picked_success_rate"):
        assert key in card["metrics"]
    assert (
        card["command"].startswith("multigrasp train --trials ") and "--seed 3" in card["command"]
    )
    assert card["created"] and card["training"]["optimizer"] == "adam"
    # Re-evaluating the saved checkpoint on the card's held-out split reproduces its metrics.
    again = evaluate_checkpoint(out, store, HAND)
    assert again["split"] == "holdout" and again["accuracy"] == card["metrics"]["accuracy"]


def test_same_seed_gives_identical_weights(store):
    cfg = TrainConfig(seed=5, **{**FAST, "epochs": 3})
    a = train(store, HAND, cfg, None, holdout=100).fit.model.state_dict()
    b = train(store, HAND, cfg, None, holdout=100).fit.model.state_dict()
    c = train(store, HAND, TrainConfig(seed=6, **{**FAST, "epochs": 3}), None, holdout=100)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], v) for k, v in c.fit.model.state_dict().items())
    assert not torch.are_deterministic_algorithms_enabled()  # restored after the fit


def test_split_and_limit():
    train_idx, hold_idx = split(1000, 500, seed=0)
    assert len(hold_idx) == 500 and not set(train_idx) & set(hold_idx)
    assert np.array_equal(split(1000, 500, seed=0)[1], hold_idx)
    assert default_holdout(5000) == 500 and default_holdout(400) == 40
    sub = subset(train_idx, 100, seed=1)
    assert len(sub) == 100 and set(sub) <= set(train_idx)
    assert np.array_equal(sub, subset(train_idx, 100, seed=1))
    with pytest.raises(TrainingDataError):
        subset(train_idx, 501, seed=1)


def test_limit_respects_n(store):
    report = train(store, HAND, TrainConfig(**{**FAST, "epochs": 1}), None, holdout=100, limit=50)
    assert (
        report.card["training_data"]["size"] == 50 and report.card["training_data"]["limit"] == 50
    )


def test_cli_train_and_evaluate(store, tmp_path, capsys):
    out = tmp_path / "ck"
    argv = ["train", "--trials", str(store), "--hand", HAND, "--epochs", "2", "--hidden", "32"]
    assert cli_main(argv + ["--limit", "60", "--holdout", "100", "--out", str(out)]) == 0
    assert json.loads((out / CARD_FILE).read_text())["training_data"]["size"] == 60
    assert "accuracy" in capsys.readouterr().out
    assert cli_main(["evaluate", "--trials", str(store), "--checkpoint", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n"] == 100


def test_store_without_trials_for_the_hand_exits_2(store, tmp_path, capsys):
    empty = tmp_path / "empty.sqlite"
    TrialStore(empty).close()
    for db, hand in ((empty, HAND), (store, "parallel_jaw")):
        argv = ["train", "--trials", str(db), "--hand", hand, "--out", str(tmp_path / "x")]
        assert cli_main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert "no trials for hand" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_mismatched_representation_shape_is_refused(tmp_path):
    path = tmp_path / "t.sqlite"
    with TrialStore(path) as s:
        rep = np.zeros((6, 5, 2), np.float32)
        s.insert(Trial(HAND, rep, 0, 0, 0, True, source="synthetic"))
    with pytest.raises(TrainingDataError, match="6×5"):
        train(path, HAND, TrainConfig(**FAST), None)


def test_planner_uses_the_trained_checkpoint(trained):
    from multigrasp.planning.planner import Planner

    _, out = trained
    rng = np.random.default_rng(0)
    # A 4 cm box on a table: enough surface for the planner to find seeds.
    box = rng.uniform([-0.02, -0.02, 0.46], [0.02, 0.02, 0.5], (4000, 3))
    table = np.c_[rng.uniform(-0.15, 0.15, (6000, 2)), np.full(6000, 0.5)]
    result = Planner(weights_dir=out.parent).plan(
        np.vstack([box, table]), hand=HAND, seed=0, collision_check=False
    )
    assert result.models["ranking"] == "decision-model"
    assert result.models["decision"] == f"decision-{HAND}"


def _write_points_store(path, n: int = 300, seed: int = 0, joint: bool = False) -> None:
    """Trials with a stored neighbourhood whose outcome is a rule of the points alone: wide
    point spreads along the closing axis fail (the representation features are noise). With
    ``joint`` the tried cell's representation score must also exceed 0.5: each input alone
    then explains only part of the outcomes."""
    from multigrasp.models.features import NEIGHBOURS, pack_neighbourhood

    dims = hand_dims(HAND)
    rng = np.random.default_rng(seed)
    with TrialStore(path) as store:
        for i in range(n):
            spread = rng.uniform(0.1, 0.9)
            pts = rng.normal(0, 1, (NEIGHBOURS, 3)) * [0.1, spread, 0.1]
            rep = rng.uniform(0, 1, (dims.num_angles, dims.num_depths, 2))
            store.insert(
                Trial(
                    hand=HAND,
                    representation=rep,
                    angle_index=0,
                    depth_index=0,
                    grasp_type_index=0,
                    success=bool(spread < 0.5 and (rep[0, 0, 0] > 0.5 or not joint)),
                    source="synthetic",
                    trial_id=f"pts-{i:05d}",
                    metadata={"neighbourhood": pack_neighbourhood(pts)},
                )
            )


def _assert_plans_with(weights_dir) -> None:
    """The planner loads the checkpoint under ``weights_dir`` and ranks a box with it."""
    from multigrasp.planning.planner import Planner

    rng = np.random.default_rng(0)
    box = rng.uniform([-0.02, -0.02, 0.46], [0.02, 0.02, 0.5], (4000, 3))
    table = np.c_[rng.uniform(-0.15, 0.15, (6000, 2)), np.full(6000, 0.5)]
    result = Planner(weights_dir=weights_dir).plan(
        np.vstack([box, table]), hand=HAND, seed=0, collision_check=False
    )
    assert result.models["ranking"] == "decision-model" and len(result.grasps) > 0


def test_points_ablation_trains_and_plans(tmp_path):

    path = tmp_path / "pts.sqlite"
    _write_points_store(path)
    cfg = TrainConfig(seed=0, input="points", **FAST)
    report = train(path, HAND, cfg, tmp_path / "w" / HAND, holdout=60)
    assert "--input points" in report.card["command"]
    losses = report.fit.epoch_loss
    assert losses[-1] < 0.7 * losses[0]
    assert report.card["metrics"]["accuracy"] > 0.8  # the rule is in the points only
    model, card = load_checkpoint(tmp_path / "w" / HAND, HAND, *hand_dims(HAND).__dict__.values())
    assert model.input == card["input"] == "points"
    # the planner feeds such a model raw neighbourhoods
    _assert_plans_with(tmp_path / "w")


def test_both_inputs_learn_what_neither_alone_can(tmp_path):
    """``--input both``: the representation and the point embedding side by side; on a rule
    that needs both it beats the points-only model clearly, and the planner feeds it."""

    path = tmp_path / "joint.sqlite"
    _write_points_store(path, n=600, joint=True)
    acc = {}
    for kind in ("points", "both"):
        cfg = TrainConfig(seed=0, input=kind, **{**FAST, "epochs": 40})
        report = train(path, HAND, cfg, tmp_path / kind / HAND, holdout=120)
        acc[kind] = report.card["metrics"]["accuracy"]
    assert acc["both"] > 0.85 and acc["both"] > acc["points"] + 0.08, acc
    _assert_plans_with(tmp_path / "both")


def test_angle_sharing_is_refused_for_points(store, capsys):
    args = ["train", "--trials", str(store), "--hand", HAND, "--out", "/tmp/unused"]
    for kind in ("points", "both"):
        assert cli_main([*args, "--input", kind, "--angle-shared"]) == 2
        assert "--angle-shared needs --input representation" in capsys.readouterr().err


def test_points_ablation_needs_stored_neighbourhoods(store):
    with pytest.raises(TrainingDataError, match="neighbourhood"):
        train(store, HAND, TrainConfig(input="points", **FAST), None)


def test_learning_curve_and_plot(store, tmp_path):
    cfg = TrainConfig(seed=0, **{**FAST, "epochs": 2})
    points, info = learning_curve(store, HAND, cfg, sizes=(100, 250), repeats=2, holdout=100)
    assert [p.size for p in points] == [100, 250, 300]  # 300 = all training trials
    assert all(len(p.accuracy) == 2 for p in points) and info["n_holdout"] == 100
    png = plot_curve(points, tmp_path / "lc.png", base_rate=info["base_rate"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_auc_matches_pairwise_definition():
    rng = np.random.default_rng(0)
    s, y = rng.integers(0, 5, 200).astype(float), rng.uniform(0, 1, 200) < 0.4
    pairs = (s[y][:, None] > s[~y][None]).mean() + 0.5 * (s[y][:, None] == s[~y][None]).mean()
    assert auc(s, y) == pytest.approx(pairs)


def test_point_feature_ablation_model_shapes_and_blob():
    from multigrasp.models.decision import masked_bce
    from multigrasp.models.features import (
        NEIGHBOURS,
        PointDecisionModel,
        pack_neighbourhood,
        seed_neighbourhoods,
        unpack_neighbourhood,
    )

    rng = np.random.default_rng(0)
    eye = np.eye(3)[None]
    local = seed_neighbourhoods(rng.normal(0, 0.03, (500, 3)), np.zeros((1, 3)), eye, 0.1)[0]
    assert local.shape == (NEIGHBOURS, 3) and local.dtype == np.float32
    radii = np.linalg.norm(local, axis=1)
    assert np.all(np.diff(radii) >= -1e-6)  # nearest first
    np.testing.assert_allclose(unpack_neighbourhood(pack_neighbourhood(local)), local, atol=2e-3)
    short = seed_neighbourhoods(rng.normal(0, 0.03, (10, 3)), np.zeros((1, 3)), eye, 0.1)[0]
    assert short.shape == (NEIGHBOURS, 3)
    # the grasp frame rotates the points: a quarter turn about z swaps x and y
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])[None]
    turned = seed_neighbourhoods(np.array([[0.05, 0.0, 0.0]]), np.zeros((1, 3)), R, 0.1)[0, 0]
    np.testing.assert_allclose(turned, [0.0, -0.5, 0.0], atol=1e-6)
    dims = hand_dims(HAND)
    torch.manual_seed(0)
    model = PointDecisionModel(dims.num_angles, dims.num_depths, dims.num_types, hidden=32)
    pts = torch.from_numpy(np.stack([local, short]))
    out = model(pts)
    assert out.shape == (2, dims.num_angles, dims.num_depths, dims.num_types)
    # Permuting the points does not change the output (max-pool).
    assert torch.allclose(out, model(pts[:, torch.randperm(NEIGHBOURS)]), atol=1e-6)
    zero = torch.zeros(2, dtype=torch.long)
    masked_bce(out, zero, zero, zero, torch.tensor([1.0, 0.0])).backward()
    assert model.encoder.point_mlp[0].weight.grad.abs().sum() > 0
    # "both": neighbourhood then representation in one row, split back exactly by the model
    from multigrasp.models.features import HybridDecisionModel, joint_inputs

    rep = rng.uniform(0, 1, (2, dims.num_angles, dims.num_depths, 2)).astype(np.float32)
    joint = joint_inputs(pts.numpy(), rep)
    assert joint.shape == (2, NEIGHBOURS * 3 + rep[0].size)
    np.testing.assert_array_equal(joint[:, NEIGHBOURS * 3 :].reshape(rep.shape), rep)
    hybrid = HybridDecisionModel(dims.num_angles, dims.num_depths, dims.num_types, hidden=32)
    out = hybrid(torch.from_numpy(joint))
    assert out.shape == (2, dims.num_angles, dims.num_depths, dims.num_types)
    changed = joint.copy()
    changed[:, -1] += 0.5  # the representation half reaches the logits
    assert not torch.allclose(out, hybrid(torch.from_numpy(changed)))


def test_pooled_stores_train_on_their_union(store, tmp_path, capsys):
    """Two stores (exploration + on-policy) pool into one training set; the card lists both;
    a store given twice (its trial ids twice) is refused."""
    other = tmp_path / "other.sqlite"
    _write_rule_store(other, n=100, seed=1)
    with TrialStore(other) as s:  # distinct ids: another run
        t = s.read()
    renamed = tmp_path / "renamed.sqlite"
    with TrialStore(renamed) as s:
        for i in range(len(t)):
            s.insert(
                Trial(
                    hand=HAND, representation=t.features[i], angle_index=int(t.a[i]),
                    depth_index=int(t.d[i]), grasp_type_index=int(t.c[i]),
                    success=bool(t.success[i]), source="synthetic", trial_id=f"more-{i:05d}",
                )
            )  # fmt: skip
    report = train([store, renamed], HAND, TrainConfig(seed=0, **{**FAST, "epochs": 1}), None)
    data = report.card["training_data"]
    assert data["store_trials"] == 500 and data["store"] == [str(store), str(renamed)]
    assert f"--trials {store} {renamed} " in report.card["command"]
    with pytest.raises(TrainingDataError, match="share trial ids"):
        train([store, store], HAND, TrainConfig(seed=0, **FAST), None)
    out = tmp_path / "ckpt"
    args = ["train", "--trials", str(store), str(renamed), "--hand", HAND, "--epochs", "1"]
    assert cli_main([*args, "--no-progress", "--out", str(out)]) == 0
    card = json.loads((out / CARD_FILE).read_text())
    assert card["training_data"]["size"] == 450  # 500 pooled, 50 held out (10 %)


def test_reading_a_store_leaves_its_file_unchanged(store):
    before = store.read_bytes()
    train(store, HAND, TrainConfig(seed=0, **{**FAST, "epochs": 1}), None)
    assert store.read_bytes() == before  # a shipped training set stays byte-identical


def test_turned_inputs_are_the_neighbourhoods_of_turned_grasp_frames():
    """rotated_inputs(q, k) is the neighbourhood read in the grasp frame turned by -k·π/A, so
    the grasp that angle a saw in q, angle a + k sees in the turned input; the representation
    moves k angle cells (circularly), and a "both" row turns both halves."""
    from multigrasp.models.features import joint_inputs, rotated_inputs, seed_neighbourhoods
    from multigrasp.models.representation.base import grasp_rotation

    dims = hand_dims(HAND)
    A, D = dims.num_angles, dims.num_depths
    rng = np.random.default_rng(1)
    cloud, views = rng.normal(0, 0.03, (3000, 3)), rng.normal(size=(3, 3))
    centres, shift = cloud[:3], np.array([2, -3, 5])
    frame0 = grasp_rotation(views, np.zeros(3))
    local = seed_neighbourhoods(cloud, centres, frame0, 0.1)
    turned_frames = seed_neighbourhoods(
        cloud, centres, grasp_rotation(views, -shift * np.pi / A), 0.1
    )
    k = torch.from_numpy(shift)
    turned = rotated_inputs("points", torch.from_numpy(local), k, A, D).numpy()
    np.testing.assert_allclose(turned, turned_frames, atol=1e-6)
    rep = rng.uniform(0, 1, (3, A, D, 2)).astype(np.float32)
    rolled = rotated_inputs("representation", torch.from_numpy(rep), k, A, D).numpy()
    for i, s in enumerate(shift):
        np.testing.assert_array_equal(rolled[i], np.roll(rep[i], s, axis=0))
    both = rotated_inputs("both", torch.from_numpy(joint_inputs(local, rep)), k, A, D).numpy()
    np.testing.assert_allclose(both, joint_inputs(turned_frames, rolled), atol=1e-6)


def _write_tried_at_one_angle_store(path, angle: int, n: int = 600) -> None:
    """Points trials all tried at ``angle``: a grasp holds when the neighbourhood is narrow
    along that angle's closing direction (spread < 0.5 of the max width), whatever its spread
    across it."""
    from multigrasp.models.features import NEIGHBOURS, pack_neighbourhood

    dims = hand_dims(HAND)
    theta = angle * np.pi / dims.num_angles
    closing = np.array([0.0, np.cos(theta), np.sin(theta)])
    across = np.array([0.0, -np.sin(theta), np.cos(theta)])
    rng = np.random.default_rng(0)
    with TrialStore(path) as store:
        for i in range(n):
            spread, other = rng.uniform(0.1, 0.9, 2)
            g = rng.normal(0, 1, (NEIGHBOURS, 3))
            pts = g[:, :1] * [0.1, 0, 0] + g[:, 1:2] * spread * closing + g[:, 2:] * other * across
            store.insert(
                Trial(
                    hand=HAND,
                    representation=np.zeros((dims.num_angles, dims.num_depths, 2)),
                    angle_index=angle,
                    depth_index=0,
                    grasp_type_index=0,
                    success=bool(spread < 0.5),
                    source="synthetic",
                    trial_id=f"one-angle-{i:05d}",
                    metadata={"neighbourhood": pack_neighbourhood(pts)},
                )
            )


def test_rotation_augmentation_teaches_angles_never_tried(tmp_path):
    """Trials tried only at angle 3 (45°); trained with ±3-step turns the model also judges
    angles 0 and 6, which no trial tried: a neighbourhood long along y fails at angle 0
    (closing along y) and holds at angle 6 (closing along z), and one long along z the
    other way round."""
    from multigrasp.models.features import NEIGHBOURS

    path = tmp_path / "one-angle.sqlite"
    _write_tried_at_one_angle_store(path, angle=3)
    fast = {**FAST, "epochs": 40, "milestones": (26,)}
    report = train(path, HAND, TrainConfig(seed=0, input="points", rotate=3, **fast), None, 60)
    assert "--rotate 3" in report.card["command"] and report.card["training"]["rotate"] == 3
    g = np.random.default_rng(5).normal(0, 1, (2, NEIGHBOURS, 3))
    long_y, long_z = g[0] * [0.1, 0.8, 0.15], g[1] * [0.1, 0.15, 0.8]
    with torch.no_grad():
        logits = report.fit.model(torch.from_numpy(np.stack([long_y, long_z]).astype(np.float32)))
    holds = torch.sigmoid(logits[:, :, 0, 0]).numpy()  # (2 clouds, A angles), depth 0, type 0
    assert holds[0, 0] < 0.5 < holds[0, 6]
    assert holds[1, 6] < 0.5 < holds[1, 0]
