"""The planner end to end on synthetic clutter, checked against the scenes' true geometry."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from multigrasp.cli import main as cli_main
from multigrasp.errors import (
    EmptyWorkspaceError,
    InvalidCloudError,
    InvalidParameterError,
    UnknownGraspTypeError,
    UnknownHandError,
)
from multigrasp.hands import get_hand
from multigrasp.planning import collision
from multigrasp.planning.planner import (
    ANTIPODAL_SCALE,
    MIN_ANTIPODAL,
    MIN_SCORE,
    Planner,
    antipodal_weight,
    centroid_weight,
    thumb_side,
)
from multigrasp.planning.preprocess import object_segments, preprocess, select_seeds
from multigrasp.planning.ranking import contacts_hold
from multigrasp.planning.response import plan_response
from multigrasp.sim.camera import SIM_STREAM, DepthCamera, look_at
from multigrasp.sim.objects import SimObject
from multigrasp.sim.scenes import Scene, _camera_pose, make_scene, make_table


@pytest.fixture(scope="module")
def planner() -> Planner:
    return Planner()


def _scene(seed: int, n: int):
    scene = make_scene(seed=seed, num_objects=n)
    return scene, scene.render(np.random.default_rng(seed))


# Exact point-to-primitive signed distances, written independently of the planner's check.
def _capsule_depth(p: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(ab @ ab, 1e-12), 0, 1)
    return r - np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _box_depth(p: np.ndarray, c: np.ndarray, R: np.ndarray, h: np.ndarray) -> np.ndarray:
    local = np.abs((p - c) @ R)
    q = local - h
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    inside = np.minimum(q.max(axis=1), 0)
    return -(outside + inside)


def _max_penetration(prim: dict, k: int, pts: np.ndarray) -> float:
    depth = [
        _capsule_depth(pts, a, b, r)
        for a, b, r in zip(prim["cap_a"][k], prim["cap_b"][k], prim["cap_r"], strict=True)
    ]
    depth += [
        _box_depth(pts, c, R, h)
        for c, R, h in zip(prim["box_c"][k], prim["box_R"][k], prim["box_h"], strict=True)
    ]
    return float(np.max(depth))


@pytest.mark.parametrize("seed,n", [(1, 3), (2, 5), (3, 7)])
def test_clutter_grasps_are_valid(planner: Planner, seed: int, n: int):
    scene, cloud = _scene(seed, n)
    res = planner.plan(cloud.points, top_k=20, seed=0)
    g, hand = res.grasps, res.hand
    assert len(g) >= 10, f"only {len(g)} grasps on a {n}-object scene"
    assert g.collision_free.all()
    # Ranked.
    assert np.all(np.diff(g.score) <= 1e-6)
    # Proper rotations, widths in range.
    assert np.allclose(np.linalg.det(g.rotation), 1, atol=1e-4)
    assert np.allclose(g.rotation.transpose(0, 2, 1) @ g.rotation, np.eye(3), atol=1e-4)
    assert np.all((g.width >= 0) & (g.width <= hand.max_width + 1e-6))
    prim = collision.posed_primitives(hand, g.q_preshape, g.wrist)
    plane = scene.table_plane_camera()
    meshes = trimesh.util.concatenate(scene.meshes_camera())
    _, surf_dist, _ = trimesh.proximity.closest_point(meshes, g.translation.astype(np.float64))
    for k in range(len(g)):
        # No observed point more than 2 mm inside the posed hand.
        assert _max_penetration(prim, k, cloud.points) <= 0.002
        # Nothing below the support plane.
        n_, d_ = np.asarray(plane[:3]), float(plane[3])
        cap_low = np.minimum(prim["cap_a"][k] @ n_, prim["cap_b"][k] @ n_) + d_ - prim["cap_r"]
        assert cap_low.min() >= -0.001
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        for c, R, h in zip(prim["box_c"][k], prim["box_R"][k], prim["box_h"], strict=True):
            assert ((c + (corners * h) @ R.T) @ n_ + d_).min() >= -0.001
    # Every grasp point is on an object.
    assert surf_dist.max() <= 0.015


def test_deterministic_under_seed(planner: Planner):
    _, cloud = _scene(4, 4)
    a = planner.plan(cloud.points, seed=3)
    b = planner.plan(cloud.points, seed=3)
    assert np.array_equal(a.grasps.translation, b.grasps.translation)
    assert np.array_equal(a.grasps.type_index, b.grasps.type_index)


def test_explore_mode_and_type_filter(planner: Planner):
    _, cloud = _scene(5, 4)
    res = planner.plan(cloud.points, mode="explore", seed=1, top_k=10)
    assert res.models["ranking"] == "explore"
    assert len(res.grasps) > 0 and res.grasps.collision_free.all()
    names = [res.hand.grasp_types[0].name, res.hand.grasp_types[5].name]
    res2 = planner.plan(cloud.points, grasp_types=names, seed=1)
    assert set(res2.grasps.type_index.tolist()) <= {0, 5}


class _UnsureOfOneType:
    """A decision model sure of every type but one (p = 0.5 there, 0.999 elsewhere)."""

    input = "representation"
    name = "unsure-of-one"

    def __init__(self, unsure: int, num_types: int):
        self.unsure, self.num_types = unsure, num_types

    def predict(self, features, needed=None):
        p = np.full(features.shape[:3] + (self.num_types,), 0.999, np.float32)
        p[..., self.unsure] = 0.5
        return p


def test_uncertain_exploration_draws_the_type_the_model_is_unsure_of(planner: Planner):
    """explore_types="uncertain" draws each seed's type by p(1-p): here almost always the one
    type at p = 0.5 (weight 0.25 against 0.001 for each of the others)."""
    _, cloud = _scene(5, 4)
    hand = planner.plan(cloud.points, top_k=1, collision_check=False).hand
    unsure = Planner()
    unsure._decision[hand.name] = _UnsureOfOneType(2, len(hand.grasp_types))
    kw = dict(mode="explore", seed=1, top_k=20, collision_check=False)
    res = unsure.plan(cloud.points, explore_types="uncertain", **kw)
    assert res.models["ranking"] == "explore" and res.models["decision"] == "unsure-of-one"
    types = res.grasps.type_index
    assert len(types) >= 10 and np.mean(types == 2) > 0.8
    uniform = unsure.plan(cloud.points, **kw).grasps.type_index
    assert np.mean(uniform == 2) < 0.3  # the paper's draw ignores the model
    with pytest.raises(InvalidParameterError, match="decision model"):
        unsure.plan(cloud.points, hand="parallel_jaw", explore_types="uncertain", **kw)
    with pytest.raises(InvalidParameterError, match="explore_types"):
        unsure.plan(cloud.points, explore_types="greedy", **kw)


def test_exploit_skips_cells_below_the_antipodal_floor(planner: Planner):
    """Exploit ranks only cells the representation rates >= min_antipodal (both rankings);
    explore (the paper's data-collection policy) ignores the floor."""
    _, cloud = _scene(9, 6)
    kw = dict(seed=2, top_k=100, max_candidates=2000, candidates_per_seed=20)
    for hand in ("inspire", "parallel_jaw"):
        low = planner.plan(cloud.points, hand=hand, min_antipodal=0.0, **kw).grasps
        assert (low.antipodal_score < 0.5).any()  # the scene has poor cells to drop
        high = planner.plan(cloud.points, hand=hand, min_antipodal=0.5, **kw).grasps
        assert len(high) > 0 and (high.antipodal_score >= 0.5).all()
    explore = planner.plan(cloud.points, mode="explore", min_antipodal=1.0, **kw).grasps
    assert (explore.antipodal_score < 1.0).any()
    with pytest.raises(InvalidParameterError, match="min_antipodal"):
        planner.plan(cloud.points, min_antipodal=1.5)


def _cells(g) -> list[tuple[int, int, int, int]]:
    """(seed, angle, depth, type) of each grasp: the same cell in two plans of one scene."""
    return list(zip(g.seed, g.angle_index, g.depth_index, g.type_index, strict=True))


def test_antipodal_weight_discounts_the_model_below_the_scale(planner: Planner):
    """With a decision model, exploit's score is the model's probability × min(1, s / scale),
    s the cell's antipodal score (cells at or above the scale keep it in full); 0 turns the
    weight off, and the antipodal prior's ranking never gets it."""
    np.testing.assert_allclose(
        antipodal_weight(np.array([0.0, 0.3, 0.6, 1.0]), 0.6), [0, 0.5, 1, 1]
    )
    _, cloud = _scene(9, 6)
    kw = dict(seed=2, top_k=100, max_candidates=2000, candidates_per_seed=20)
    kw.update(min_score=0.0, centroid_scale=0.0, min_antipodal=0.0)
    off = planner.plan(cloud.points, antipodal_scale=0.0, **kw).grasps
    on = planner.plan(cloud.points, **kw).grasps
    where = {k: i for i, k in enumerate(_cells(off))}
    both = [(i, where[k]) for i, k in enumerate(_cells(on)) if k in where]
    assert len(both) >= 10
    i, j = np.array(both).T
    weight = np.minimum(on.antipodal_score[i] / ANTIPODAL_SCALE, 1.0)
    assert (weight < 1.0).any() and (weight == 1.0).any()  # both kinds of cell are compared
    np.testing.assert_allclose(on.score[i], off.score[j] * weight, rtol=1e-5, atol=1e-6)
    prior = [
        planner.plan(cloud.points, hand="parallel_jaw", antipodal_scale=a, **kw) for a in (0, 1)
    ]
    np.testing.assert_array_equal(prior[0].grasps.score, prior[1].grasps.score)
    with pytest.raises(InvalidParameterError, match="antipodal_scale"):
        planner.plan(cloud.points, antipodal_scale=1.5)


def test_exploit_returns_only_grasps_at_or_above_min_score(planner: Planner):
    """min_score drops low-scoring grasps in exploit mode (possibly all of them); by default
    it is MIN_SCORE under the decision model and off under the antipodal prior; explore ignores
    it; the grasps that pass are the unfiltered plan's best ones."""
    _, cloud = _scene(9, 6)
    kw = dict(seed=2, top_k=100, max_candidates=2000, candidates_per_seed=20)
    every = planner.plan(cloud.points, min_score=0.0, **kw)
    assert every.models["ranking"] == "decision-model"
    assert every.grasps.score.min() < MIN_SCORE  # the scene has grasps the default drops
    default = planner.plan(cloud.points, **kw).grasps
    assert 0 < len(default) and (default.score >= MIN_SCORE).all()
    tau = float(np.median(every.grasps.score))
    kept = planner.plan(cloud.points, min_score=tau, **kw).grasps
    assert 0 < len(kept) < len(every.grasps) and (kept.score >= tau).all()
    np.testing.assert_allclose(kept.score[0], every.grasps.score[0])  # the best is unchanged
    assert len(planner.plan(cloud.points, min_score=1.0, **kw).grasps) == 0
    assert len(planner.plan(cloud.points, mode="explore", min_score=1.0, **kw).grasps) > 0
    prior = planner.plan(cloud.points, hand="parallel_jaw", **kw)
    assert prior.models["ranking"] == "antipodal-prior"
    assert prior.grasps.score.min() < MIN_SCORE  # not cut by default
    with pytest.raises(InvalidParameterError, match="min_score"):
        planner.plan(cloud.points, min_score=-0.1)


def _placed(meshes: list[trimesh.Trimesh], xy: list[tuple[float, float]]):
    """Meshes lying on the table at ``xy`` (m), seen from above; (scene, cloud)."""
    objects, poses = [], []
    for i, (mesh, (x, y)) in enumerate(zip(meshes, xy, strict=True)):
        mesh = mesh.copy()
        mesh.apply_translation(-mesh.center_mass)
        objects.append(SimObject(mesh, f"obj{i}", "household", 0.2, 0.8, [mesh]))
        pose = np.eye(4)
        pose[:3, 3] = (x, y, -mesh.bounds[0, 2])
        poses.append(pose)
    camera = DepthCamera(pose=_camera_pose(np.random.default_rng(0), (0.6, 0.6), 0.1), **SIM_STREAM)
    scene = Scene(objects, poses, make_table(), camera, 0)
    return scene, scene.render(np.random.default_rng(0))


def test_exploit_drops_grasps_whose_raw_contacts_are_below_the_floor(planner: Planner):
    """Exploit re-measures each returned grasp's contacts on the raw outline and keeps only
    those scoring at least min_antipodal; a 9 cm box (diagonal grasps across its corners)
    has grasps the check drops, and min_antipodal=0 turns it off."""
    _, cloud = _placed([trimesh.creation.box(extents=(0.09, 0.09, 0.09))], [(0.0, 0.0)])
    scene = preprocess(cloud.points, camera_pose=cloud.camera_pose)
    kw = dict(camera_pose=cloud.camera_pose, seed=0, top_k=30, min_score=0.0,
              max_candidates=2000, candidates_per_seed=4)  # fmt: skip

    def holds(grasps, floor):
        rep = planner.representation
        return [contacts_hold(rep, scene, grasps, j, floor) for j in range(len(grasps))]

    kept = planner.plan(cloud.points, **kw).grasps
    assert len(kept) > 0 and all(holds(kept, MIN_ANTIPODAL))
    # without the check, the representation's floor alone lets some of them through
    assert not all(holds(planner.plan(cloud.points, contact_check=False, **kw).grasps,
                         MIN_ANTIPODAL))  # fmt: skip
    off = planner.plan(cloud.points, min_antipodal=0.0, **kw).grasps
    assert not all(holds(off, MIN_ANTIPODAL))


def test_thumb_side_turns_a_grasp_to_its_twin_when_the_centroid_is_across_the_palm(
    planner: Planner,
):
    """The twin is the same parallel grasp (approach, closing line, contacts swapped), and
    afterwards every known centroid lies on the thumb's side of the grasp plane (where the
    wrist's +y points); grasps already so, or with no centroid, are kept."""
    _, cloud = _placed([trimesh.creation.box(extents=(0.05, 0.06, 0.07))], [(0.0, 0.0)])
    g = planner.plan(cloud.points, camera_pose=cloud.camera_pose, mode="explore", seed=0).grasps
    _, first = np.unique(g.seed, return_index=True)  # one grasp per seed: one centroid each
    g = g.take(np.sort(first))
    assert len(g) >= 6
    side = np.where(np.arange(len(g)) % 3 == 0, 0.03, -0.03)  # toward / away from the thumb
    centroids = np.full((int(g.seed.max()) + 1, 3), np.nan)
    centroids[g.seed] = g.translation + side[:, None] * g.wrist[:, :3, 1]
    unknown = np.arange(len(g)) % 3 == 2
    centroids[g.seed[unknown]] = np.nan
    out = thumb_side(g, centroids)
    flipped = np.arange(len(g)) % 3 == 1
    for name in ("rotation", "wrist", "pregrasp"):
        assert np.array_equal(getattr(out, name)[~flipped], getattr(g, name)[~flipped])
    assert np.array_equal(out.translation, g.translation) and np.array_equal(out.q_grasp, g.q_grasp)
    R0, R1 = g.rotation[flipped], out.rotation[flipped]
    assert np.allclose(R1[:, :, 0], R0[:, :, 0], atol=1e-6)  # same approach
    assert np.allclose(R1[:, :, 1:], -R0[:, :, 1:], atol=1e-6)  # half a turn about it
    assert np.allclose(np.linalg.det(R1), 1.0, atol=1e-5)
    # the thumb now sits where the fingers closed before, and the other way round
    hand = planner.plan(cloud.points, mode="explore", seed=0, top_k=1).hand

    def contacts(grasps):
        thumb, fingers = hand.contact_points(grasps.q_preshape, grasps.type_index)
        w = grasps.wrist.astype(np.float64)
        return [np.einsum("kij,kj->ki", w[:, :3, :3], p) + w[:, :3, 3] for p in (thumb, fingers)]

    (t0, f0), (t1, f1) = contacts(g.take(flipped)), contacts(out.take(flipped))
    assert np.allclose(t1, f0, atol=1e-4) and np.allclose(f1, t0, atol=1e-4)
    assert np.allclose(out.pregrasp[:, :3, 3] - out.wrist[:, :3, 3],
                       g.pregrasp[:, :3, 3] - g.wrist[:, :3, 3], atol=1e-6)  # fmt: skip
    known = ~unknown
    normal = out.rotation[known, :, 2]
    off = np.einsum("kj,kj->k", centroids[g.seed[known]] - g.translation[known], normal)
    thumb = np.einsum("kj,kj->k", out.wrist[known, :3, 1], normal)
    assert (off * thumb > 0).all()  # centroid and thumb base on one side of the grasp plane


def test_exploit_grasps_hold_the_object_on_the_thumb_side(planner: Planner):
    """A 9 cm jar: every returned grasp has the jar's axis on the thumb's side of the grasp
    plane (the segment centroid of a partial view sits up to ~1 cm off the true axis)."""
    jar = trimesh.creation.cylinder(radius=0.045, height=0.09, sections=48)
    _, cloud = _placed([jar], [(0.0, 0.0)])
    g = planner.plan(cloud.points, camera_pose=cloud.camera_pose, seed=0, top_k=10,
                     min_score=0.0).grasps  # fmt: skip
    assert len(g) >= 5
    axis = np.linalg.inv(cloud.camera_pose) @ np.array([0.0, 0.0, 0.045, 1.0])
    normal = g.rotation[:, :, 2]
    off = np.einsum("kj,kj->k", axis[:3] - g.translation, normal)
    thumb = np.sign(np.einsum("kj,kj->k", g.wrist[:, :3, 1], normal))
    assert (off * thumb > -0.01).all()


def test_object_segments_split_separate_objects():
    box = trimesh.creation.box(extents=(0.06, 0.05, 0.05))
    _, cloud = _placed([box, box, box], [(-0.12, 0.0), (0.12, 0.0), (0.151, 0.09)])
    scene = preprocess(cloud.points, camera_pose=cloud.camera_pose)
    labels = object_segments(scene)
    # each rendered object's voxels: the voxel of each raw point carries the truth label
    truth = np.full(len(scene.points), -1)
    truth[scene.raw_voxel] = cloud.labels
    for k in range(3):
        seg = labels[(truth == k) & (labels >= 0)]
        assert len(seg) > 20 and np.bincount(seg).max() >= 0.9 * len(seg)  # one segment each
    main = [np.bincount(labels[(truth == k) & (labels >= 0)]).argmax() for k in range(3)]
    assert main[0] != main[1] and main[0] != main[2] and main[1] != main[2]
    assert (labels[truth == -1] == -1).mean() > 0.99  # the table is not an object


def test_centroid_weight_prefers_the_middle_of_a_long_object(planner: Planner):
    pin = trimesh.creation.cylinder(radius=0.025, height=0.30, sections=40)
    pin.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    world, cloud = _placed([pin], [(0.0, 0.0)])
    scene = preprocess(cloud.points, camera_pose=cloud.camera_pose)
    centre = np.linalg.inv(cloud.camera_pose) @ np.array([0.0, 0.0, 0.025, 1.0])
    seeds = select_seeds(scene, 1024, np.random.default_rng(0))
    labels = object_segments(scene)
    seeds = seeds[labels[seeds] == np.bincount(labels[labels >= 0]).argmax()]  # on the pin
    assert len(seeds) > 100
    off = np.abs((cloud.camera_pose[:3, :3] @ (scene.points[seeds] - centre[:3]).T)[0])
    w = centroid_weight(scene, seeds, 0.06)
    assert w[off < 0.02].min() > 0.75 and w[off > 0.12].max() < 0.3
    kw = dict(camera_pose=cloud.camera_pose, seed=0, top_k=5)
    best = planner.plan(cloud.points, **kw).grasps
    flat = planner.plan(cloud.points, centroid_scale=0.0, **kw).grasps

    def along(g):
        return np.abs((cloud.camera_pose[:3, :3] @ (g.translation - centre[:3]).T)[0])

    assert along(best).max() < 0.05 and along(best).mean() < along(flat).mean()
    with pytest.raises(InvalidParameterError, match="centroid_scale"):
        planner.plan(cloud.points, centroid_scale=-1.0)


def test_prior_is_declared_and_augment_runs(planner: Planner):
    _, cloud = _scene(6, 3)
    res = planner.plan(cloud.points, augment=2, seed=0, top_k=5)
    assert res.models["ranking"] in ("antipodal-prior", "decision-model")
    assert len(res.grasps) > 0
    body = plan_response(res, include_geometry=True)
    g0 = body["grasps"][0]
    for key in (
        "rank",
        "score",
        "antipodal_score",
        "grasp_type",
        "grasp_type_index",
        "angle_index",
        "depth_index",
        "width",
        "depth",
        "grasp_pose",
        "hand_pose",
        "pregrasp_hand_pose",
        "posture",
        "collision_free",
        "representation",
        "geometry",
    ):
        assert key in g0
    assert {"type"} <= set(g0["geometry"][0]) and g0["geometry"][0]["type"] in ("capsule", "box")
    assert np.asarray(g0["representation"]).shape == (12, 5, 2)
    json.dumps(body)


def test_collision_check_off_is_reported(planner: Planner):
    _, cloud = _scene(7, 3)
    res = planner.plan(cloud.points, collision_check=False, seed=0)
    assert len(res.grasps) > 0
    assert not res.grasps.collision_free.any()


def test_bad_input_raises_specific_errors(planner: Planner):
    _, cloud = _scene(8, 3)
    pts = cloud.points
    with pytest.raises(InvalidCloudError):
        planner.plan(np.zeros((0, 3)))
    with pytest.raises(InvalidCloudError):
        planner.plan(np.zeros((100, 2)))
    bad = pts.copy()
    bad[10, 1] = np.nan
    with pytest.raises(InvalidCloudError, match="NaN"):
        planner.plan(bad)
    bad[10, 1] = np.inf
    with pytest.raises(InvalidCloudError):
        planner.plan(bad)
    with pytest.raises(EmptyWorkspaceError):
        planner.plan(pts, workspace={"min": [5, 5, 5], "max": [6, 6, 6]})
    with pytest.raises(InvalidParameterError):
        planner.plan(pts, workspace={"min": [1, 1, 1], "max": [0, 0, 0]})
    with pytest.raises(UnknownGraspTypeError):
        planner.plan(pts, grasp_types=["no_such_type"])
    with pytest.raises(UnknownHandError):
        planner.plan(pts, hand="no_such_hand")
    with pytest.raises(InvalidParameterError):
        planner.plan(pts, top_k=0)
    with pytest.raises(InvalidParameterError):
        planner.plan(pts, camera_pose=np.ones((4, 4)))


def test_cli_json_and_table(tmp_path, capsys):
    _, cloud = _scene(9, 3)
    path = tmp_path / "cloud.npy"
    np.save(path, cloud.points)
    assert cli_main(["plan", str(path), "--json", "--top-k", "3", "--seed", "0"]) == 0
    body = json.loads(capsys.readouterr().out)
    assert set(body) >= {"grasps", "timing_ms", "models"}
    assert "collision" in body["timing_ms"] and "total" in body["timing_ms"]
    assert cli_main(["plan", str(path), "--top-k", "3"]) == 0
    out = capsys.readouterr().out
    assert "rank" in out and "ms" in out
    assert cli_main(["plan", str(path), "--min-score", "1.0"]) == 0
    assert "the confidence cut (min_score 1.0) refused every cell" in capsys.readouterr().out
    assert cli_main(["plan", str(tmp_path / "missing.npy")]) == 2


def test_no_objects_and_no_return_points(planner: Planner):
    # A bare table: no seeds, no grasps, no crash.
    u, v = np.meshgrid(np.linspace(-0.3, 0.3, 200), np.linspace(-0.3, 0.3, 200))
    table = np.stack([u.ravel(), v.ravel(), np.full(u.size, 0.6)], 1).astype(np.float32)
    for mode in ("exploit", "explore"):
        res = planner.plan(table, seed=0, mode=mode)
        assert len(res.grasps) == 0
    # Depth cameras emit (0,0,0) for no-return pixels: dropped, same answer as without them.
    _, cloud = _scene(10, 3)
    with_zeros = np.concatenate([np.zeros((5000, 3), np.float32), cloud.points])
    a = planner.plan(cloud.points, seed=0, top_k=5)
    b = planner.plan(with_zeros, seed=0, top_k=5)
    assert np.allclose(a.grasps.translation, b.grasps.translation)
    with pytest.raises(InvalidCloudError):
        planner.plan(np.zeros((1000, 3), np.float32))


def test_shipped_inspire_model_is_the_default(planner: Planner):
    _, cloud = _scene(11, 3)
    res = planner.plan(cloud.points, seed=0, top_k=3)
    assert res.models["ranking"] == "decision-model"
    assert res.models["decision"]
    # The parallel jaw ships none, and says so.
    res = planner.plan(cloud.points, seed=0, top_k=3, hand="parallel_jaw")
    assert res.models["ranking"] == "antipodal-prior" and res.models["decision"] is None


def test_second_pass_when_the_best_cells_collide(planner: Planner):
    """When fewer than top_k of the first pass's candidates (each seed's best cell) survive
    collision, other cells of the same seeds get a second pass: more valid, distinct grasps."""
    _, cloud = _scene(6, 8)
    kw = dict(camera_pose=cloud.camera_pose, seed=0, num_seeds=256, top_k=100, max_candidates=60)
    two = planner.plan(cloud.points, **kw)
    one = planner.plan(cloud.points, second_pass=False, **kw)
    assert len(one.grasps) < 60  # some of the first pass collided or were suppressed
    assert len(two.grasps) > len(one.grasps) and two.num_candidates > one.num_candidates
    g = two.grasps
    assert g.collision_free.all() and np.all(np.diff(g.score) <= 0)  # still best first
    for j in range(len(g)):  # still non-suppressed: no two within 2 cm and 30 degrees
        d = np.linalg.norm(g.translation - g.translation[j], axis=1)
        tr = np.einsum("kab,ab->k", g.rotation, g.rotation[j])
        ang = np.arccos(np.clip((tr - 1) / 2, -1, 1))
        assert ((d < 0.02) & (ang < np.deg2rad(30.0))).sum() == 1  # itself only
    # explore mode keeps the paper's one drawn cell per seed: no second pass
    ex = planner.plan(cloud.points, mode="explore", **kw)
    assert ex.num_candidates <= 60


def _jar_from_above(x: float):
    """A 9 cm jar at (x, 0) under a camera 0.4 m straight above the origin, whose image ends
    at x ≈ 0.21 m at the jar's top; (jar mesh in the cloud frame, cloud)."""
    jar = trimesh.creation.cylinder(radius=0.045, height=0.09, sections=48)
    pose = np.eye(4)
    pose[:3, 3] = (x, 0.0, 0.045)
    camera = DepthCamera(pose=look_at((0.0, 0.0, 0.4), (0.0, 0.0, 0.0), up=(0, 1, 0)), **SIM_STREAM)
    scene = Scene([SimObject(jar, "jar", "household", 0.2, 0.8, [jar])], [pose], make_table(),
                  camera, 0)  # fmt: skip
    cloud = scene.render(np.random.default_rng(0))
    return jar.copy().apply_transform(np.linalg.inv(cloud.camera_pose) @ pose), cloud


def _deepest_finger(planner: Planner, jar: trimesh.Trimesh, cloud) -> np.ndarray:
    """(K,) m: how deep each returned pre-shaped hand's spheres reach into the true jar."""
    g = planner.plan(cloud.points, camera_pose=cloud.camera_pose, seed=0, top_k=10,
                     min_score=0.0).grasps  # fmt: skip
    centers, radii = collision.posed_spheres(get_hand("inspire"), g.q_preshape, g.wrist)
    return np.array([(trimesh.proximity.signed_distance(jar, c) + radii).max() for c in centers])


def test_exploit_keeps_fingers_out_of_the_hidden_part_of_a_cut_off_object(planner, monkeypatch):
    """The image border cuts the jar's top in two: fingers reaching past it would land inside
    the jar's unseen half. No returned hand reaches more than 5 mm into it (the pre-shape may
    brush the surface); a jar wholly in view still gets its grasps."""
    jar, cloud = _jar_from_above(0.22)
    assert (_deepest_finger(planner, jar, cloud) < 0.005).all()
    seen_jar, seen = _jar_from_above(0.0)
    assert len(_deepest_finger(planner, seen_jar, seen)) >= 5
    monkeypatch.setattr(collision, "unseen_fingers", lambda cs, c, r, f: np.zeros(len(c), bool))
    assert _deepest_finger(planner, jar, cloud).max() > 0.01  # the point checks alone do not


def test_pruning_skips_work_and_changes_no_plan(planner: Planner, monkeypatch):
    # Seeds whose centroid weight is below min_score, or none of whose views is in the cone,
    # are not represented, and rows whose score ceiling is below it get no forward pass: the
    # bounds are exact, so the plan is the one computed without them.
    from multigrasp.models.decision import DecisionPolicy
    from multigrasp.models.representation.analytic import AnalyticRepresentation
    from multigrasp.planning.pipeline import exploit_stages

    _, cloud = _scene(2, 5)
    represented, forwarded = [], []
    represent, predict = AnalyticRepresentation.represent, DecisionPolicy.predict

    def counting_represent(self, points, normals, seed_index, tree=None, skip=None, **kw):
        rep = represent(self, points, normals, seed_index, tree=tree, skip=skip, **kw)
        represented.append(int(rep.scores.any(axis=(1, 2)).sum()))
        return rep

    def counting_predict(self, inputs, *args, **kwargs):
        forwarded.append(len(inputs))
        return predict(self, inputs, *args, **kwargs)

    monkeypatch.setattr(AnalyticRepresentation, "represent", counting_represent)
    monkeypatch.setattr(DecisionPolicy, "predict", counting_predict)
    pruned = planner.plan(cloud.points, camera_pose=cloud.camera_pose, top_k=20, seed=0)

    def unpruned_represent(self, points, normals, seed_index, tree=None, **_):
        return counting_represent(self, points, normals, seed_index, tree=tree)

    monkeypatch.setattr(AnalyticRepresentation, "represent", unpruned_represent)
    unpruned = Planner(stages={"exploit": lambda check: exploit_stages(check, prune=False)})
    full = unpruned.plan(cloud.points, camera_pose=cloud.camera_pose, top_k=20, seed=0)
    assert represented[0] < represented[1] and forwarded[0] < forwarded[1]
    assert len(pruned.grasps) == len(full.grasps) >= 10
    for name in ("score", "translation", "rotation", "wrist", "type_index", "q_preshape"):
        np.testing.assert_array_equal(getattr(pruned.grasps, name), getattr(full.grasps, name))
