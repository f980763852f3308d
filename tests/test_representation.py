"""Analytic circular antipodal representation on shapes with known answers (docs/design.md §5)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from multigrasp.errors import InvalidCloudError
from multigrasp.models.representation import (
    DEPTHS,
    NUM_ANGLES,
    AnalyticRepresentation,
    Representation,
    contact_friction,
    friction_score,
    grasp_rotation,
)

TOP = np.array([0.0, 0.0, 1.0])


def surface(mesh: trimesh.Trimesh, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Evenly sampled surface points (metres) and their outward face normals."""
    pts, faces = trimesh.sample.sample_surface_even(mesh, count, seed=seed)
    return pts.astype(np.float32), mesh.face_normals[faces].astype(np.float32)


def with_seed(pts, nrm, seed_point, seed_normal=TOP):
    """Prepend the seed so it is index 0."""
    p = np.vstack([np.asarray(seed_point, np.float32)[None], pts])
    n = np.vstack([np.asarray(seed_normal, np.float32)[None], nrm])
    return p, n


def closing_angle(rep: Representation, axis) -> int:
    """Index of the angle whose closing (y) axis is most aligned with ``axis``."""
    y = rep.rotations()[0][:, :, 1]
    return int(np.argmax(np.abs(y @ np.asarray(axis, np.float64))))


def best_over_depth(rep: Representation) -> np.ndarray:
    return rep.scores[0].max(axis=1)  # (A,)


@pytest.fixture(scope="module")
def complete_model():
    # Complete (all-around) test clouds are denser than a partial view: widen the neighbour list.
    return AnalyticRepresentation(max_neighbours=512)


@pytest.fixture(scope="module")
def model():
    return AnalyticRepresentation()


@pytest.fixture(scope="module")
def box_rep(complete_model):
    box = trimesh.creation.box((0.05, 0.08, 0.06))
    p, n = with_seed(*surface(box, 8000), [0, 0, 0.03])
    return complete_model.represent(p, n, np.array([0]))


def test_shapes_and_dtypes(box_rep):
    a, d = NUM_ANGLES, len(DEPTHS)
    assert box_rep.scores.shape == (1, a, d) and box_rep.scores.dtype == np.float32
    assert box_rep.widths.shape == (1, a, d) and box_rep.widths.dtype == np.float32
    assert box_rep.points.shape == (1, 3) and box_rep.views.shape == (1, 3)
    assert box_rep.seed_index.dtype == np.int64
    np.testing.assert_allclose(box_rep.angles, np.arange(a) * np.pi / a, atol=1e-6)
    np.testing.assert_allclose(box_rep.depths, DEPTHS)
    assert np.all((box_rep.scores >= 0) & (box_rep.scores <= 1))
    assert np.all(box_rep.widths <= box_rep.max_width + 1e-6)
    feats = box_rep.features()
    assert feats.shape == (1, a, d, 2) and feats.dtype == np.float32
    np.testing.assert_allclose(feats[..., 1], box_rep.widths / box_rep.max_width)
    assert len(box_rep.subset(np.array([0, 0]))) == 2


def test_rotations_are_proper_with_view_as_x(box_rep):
    rots = box_rep.rotations()
    assert rots.shape == (1, NUM_ANGLES, 3, 3)
    np.testing.assert_allclose(np.linalg.det(rots), 1.0, atol=1e-5)
    eye = np.einsum("maji,majk->maik", rots, rots)
    np.testing.assert_allclose(eye, np.broadcast_to(np.eye(3), eye.shape), atol=1e-5)
    np.testing.assert_allclose(rots[0, :, :, 0], np.repeat(box_rep.views, NUM_ANGLES, 0), atol=1e-6)
    one = box_rep.rotations(np.array([3]))
    np.testing.assert_allclose(one[0], rots[0, 3], atol=1e-6)


def _viewpoint_params_to_matrix(towards, angle):
    """graspnetAPI's reference implementation."""
    axis_x = towards
    axis_y = np.array([-axis_x[1], axis_x[0], 0])
    if np.linalg.norm(axis_y) == 0:
        axis_y = np.array([0, 1, 0])
    axis_x = axis_x / np.linalg.norm(axis_x)
    axis_y = axis_y / np.linalg.norm(axis_y)
    axis_z = np.cross(axis_x, axis_y)
    r1 = np.array(
        [[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]]
    )
    r2 = np.c_[axis_x, np.c_[axis_y, axis_z]]
    return r2.dot(r1)


def test_grasp_rotation_matches_graspnet():
    rng = np.random.default_rng(1)
    views = np.vstack([rng.normal(size=(20, 3)), [[0, 0, 1.0], [0, 0, -1.0]]])
    angles = rng.uniform(0, np.pi, len(views))
    got = grasp_rotation(views, angles)
    want = np.stack([_viewpoint_params_to_matrix(v, a) for v, a in zip(views, angles, strict=True)])
    np.testing.assert_allclose(got, want, atol=1e-6)


def test_box_across_side_faces(box_rep):
    aligned = closing_angle(box_rep, [1, 0, 0])  # across the 5 cm faces
    diagonal = (aligned + NUM_ANGLES // 4) % NUM_ANGLES  # 45° off
    best = best_over_depth(box_rep)
    assert best[aligned] >= 0.9
    assert best[diagonal] <= 0.5
    assert np.all(box_rep.scores[0, aligned, :2] >= 0.9)
    np.testing.assert_allclose(box_rep.widths[0, aligned], 0.05, atol=0.01)
    along = closing_angle(box_rep, [0, 1, 0])
    np.testing.assert_allclose(box_rep.widths[0, along, 0], 0.08, atol=0.01)


def test_box_wider_than_max_width_is_infeasible(complete_model):
    box = trimesh.creation.box((0.14, 0.05, 0.05))
    p, n = with_seed(*surface(box, 8000), [0, 0, 0.025])
    rep = complete_model.represent(p, n, np.array([0]))
    wide = closing_angle(rep, [1, 0, 0])
    assert np.all(rep.scores[0, wide] == 0)
    assert np.all(rep.widths[0, wide] == pytest.approx(rep.max_width))
    assert best_over_depth(rep)[closing_angle(rep, [0, 1, 0])] >= 0.9


def test_sphere_high_at_every_angle(complete_model):
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    p, n = with_seed(*surface(sphere, 6000), [0, 0, 0.03])
    rep = complete_model.represent(p, n, np.array([0]))
    assert np.all(best_over_depth(rep) >= 0.7)
    # At the equator (depth 3 cm) the width is the diameter.
    np.testing.assert_allclose(rep.widths[0, :, 2], 0.06, atol=0.01)


def test_isolated_point_is_zero(model):
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    pts, nrm = surface(box, 3000)
    p, n = with_seed(pts + np.float32([0.5, 0, 0]), nrm, [0, 0, 0])
    rep = model.represent(p, n, np.array([0]))
    assert np.all(rep.scores == 0)


def test_wedge_apex_is_near_zero(model):
    # A roof with a 120° apex seen from above: the fingers slide off its 30° faces.
    half, rise, length = 0.04, 0.04 * np.tan(np.deg2rad(30)), 0.2
    # A triangular prism as the hull of its six corners (no polygon library needed).
    tri = [(-half, 0.0), (half, 0.0), (0.0, rise)]
    prism = trimesh.convex.convex_hull([(x, y, z) for x, y in tri for z in (0.0, length)])
    prism.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    prism.apply_translation([0, length / 2, 0])
    pts, nrm = surface(prism, 12000)
    seen = nrm[:, 2] > 0.1
    p, n = with_seed(pts[seen], nrm[seen], [0, 0, rise], TOP)
    rep = model.represent(p, n, np.array([0]))
    assert rep.scores.max() <= 0.15


def test_partial_box_top_face_only(model):
    box = trimesh.creation.box((0.05, 0.08, 0.06))
    pts, nrm = surface(box, 10000)
    top = pts[:, 2] > 0.0299
    p, n = with_seed(pts[top], nrm[top], [0, 0, 0.03])
    rep = model.represent(p, n, np.array([0]))
    narrow = closing_angle(rep, [1, 0, 0])
    assert best_over_depth(rep)[narrow] >= 0.9
    np.testing.assert_allclose(rep.widths[0, narrow, 0], 0.05, atol=0.01)


def test_tilted_view_across_a_top_face_is_not_an_edge():
    # A tilted approach cuts an 8 cm top face (its sides unseen) inside the face: the fingers
    # would press on the face itself, at 25 deg to it, not on an edge below.
    box = trimesh.creation.box((0.08, 0.08, 0.06))
    pts, nrm = surface(box, 10000)
    top = pts[:, 2] > 0.0299
    tilt = np.deg2rad(25.0)
    seed_normal = [np.sin(tilt), 0.0, np.cos(tilt)]  # view tilted in the x-z plane
    p, n = with_seed(pts[top], nrm[top], [0, 0, 0.03], seed_normal)
    # in_plane_min 0.5: the face's normal (25 deg off the seed's) counts as seen edge-on, as a
    # top face does from a tilted view of an untilted seed
    model = AnalyticRepresentation(num_views=1, max_neighbours=512, in_plane_min=0.5)
    rep = model.represent(p, n, np.array([0]))
    along_tilt = closing_angle(rep, [1, 0, 0])
    assert rep.scores[0, along_tilt].max() <= 0.1


def test_partial_cylinder_upper_half(model):
    cyl = trimesh.creation.cylinder(radius=0.025, height=0.15)
    cyl.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    pts, nrm = surface(cyl, 10000)
    seen = nrm[:, 2] >= -0.05  # what an overhead camera sees
    p, n = with_seed(pts[seen], nrm[seen], [0, 0, 0.025])
    rep = model.represent(p, n, np.array([0]))
    across = closing_angle(rep, [1, 0, 0])
    assert best_over_depth(rep)[across] >= 0.8
    along = closing_angle(rep, [0, 1, 0])
    assert np.all(rep.scores[0, along] == 0)  # 15 cm long: wider than the hand


@pytest.fixture(scope="module")
def partial_box():
    """A box seen from above and the sides: its surface minus the downward faces."""
    pts, nrm = surface(trimesh.creation.box((0.05, 0.08, 0.06)), 6000)
    keep = nrm[:, 2] > -0.5
    return pts[keep], nrm[keep]


def test_many_seeds_deterministic(model, partial_box):
    pts, nrm = partial_box
    seeds = np.arange(0, len(pts), 37)
    first = model.represent(pts, nrm, seeds)
    second = model.represent(pts, nrm, seeds)
    assert len(first) == len(seeds)
    np.testing.assert_array_equal(first.scores, second.scores)
    np.testing.assert_array_equal(first.widths, second.widths)
    np.testing.assert_array_equal(first.seed_index, seeds)
    np.testing.assert_allclose(np.linalg.norm(first.views, axis=1), 1.0, atol=1e-5)


def test_blocks_and_threads_do_not_change_the_result(model, partial_box):
    # block_size and num_threads only trade parallelism.
    pts, nrm = partial_box
    seeds = np.arange(0, len(pts), 11)
    ref = model.represent(pts, nrm, seeds)
    for block, threads in ((1, 1), (1, 2), (50, 2), (64, 1), (1024, 2)):
        other = AnalyticRepresentation(block_size=block, num_threads=threads)
        rep = other.represent(pts, nrm, seeds)
        np.testing.assert_array_equal(rep.scores, ref.scores)
        np.testing.assert_array_equal(rep.widths, ref.widths)
        np.testing.assert_array_equal(rep.views, ref.views)
    with pytest.raises(ValueError, match="block_size"):
        AnalyticRepresentation(block_size=0)


def test_empty_seed_list(model):
    rep = model.represent(np.zeros((4, 3)), np.tile(TOP, (4, 1)), np.zeros(0, np.int64))
    assert rep.scores.shape == (0, NUM_ANGLES, len(DEPTHS))


@pytest.mark.parametrize(
    "points, normals, seeds",
    [
        (np.zeros((0, 3)), np.zeros((0, 3)), np.array([0])),
        (np.zeros((5, 2)), np.zeros((5, 2)), np.array([0])),
        (np.full((5, 3), np.nan), np.tile(TOP, (5, 1)), np.array([0])),
        (np.zeros((5, 3)), np.tile(TOP, (5, 1)), np.array([7])),
        (np.zeros((5, 3)), np.tile(TOP, (4, 1)), np.array([0])),
    ],
)
def test_invalid_input(model, points, normals, seeds):
    with pytest.raises(InvalidCloudError):
        model.represent(points, normals, seeds)


def _face_outline_points(angle: float, pitch: float = 0.002) -> np.ndarray:
    """Raw points of a long box's top face (9 x 30 cm, a 2 mm grid) in a grasp frame whose
    closing axis y makes ``angle`` with the normal +u of a long face: the grasp point sits
    2 cm inside that face, so the +y contact lies on it, not at a corner; x is the approach."""
    u, v = np.meshgrid(np.arange(-0.045, 0.045 + 1e-9, pitch), np.arange(-0.15, 0.15, pitch))
    top = np.column_stack([u.ravel(), v.ravel()]) - (0.025, 0.0)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    yz = top @ rot  # rows: y = closing, z = finger direction
    return np.column_stack([np.full(len(yz), 0.005), yz])


@pytest.mark.parametrize("angle", [0.0, np.deg2rad(30.0), np.deg2rad(58.0)])
def test_contact_friction_is_the_slope_of_the_face_at_the_contact(angle):
    """A straight face crossed at angle φ to its normal needs μ = tan φ at that contact."""
    pts = _face_outline_points(angle)
    up = np.broadcast_to([-1.0, 0.0, 0.0], pts.shape)  # the top face looks back at the camera
    mu = contact_friction(pts, up, np.zeros(3), np.eye(3), 0.02, -0.01, 0.01)
    assert mu[0] == pytest.approx(np.tan(angle), abs=0.08)
    assert friction_score(mu[0]) == pytest.approx(friction_score(np.tan(angle)), abs=0.08)


def test_contact_friction_of_a_round_silhouette_is_small_and_unknown_without_points():
    t = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)
    circle = 0.03 * np.column_stack([np.zeros_like(t), np.cos(t), np.sin(t)])
    circle[:, 0] = 0.005
    out = circle * (0.0, 1.0, 1.0) / 0.03  # outward normals of the cylinder
    mu = contact_friction(circle, out, np.zeros(3), np.eye(3), 0.02, -0.01, 0.01)
    assert np.all(mu < 0.15)  # the apex of a 3 cm cylinder, both sides
    few = contact_friction(circle[::100], out[::100], np.zeros(3), np.eye(3), 0.02, -0.01, 0.01)
    assert np.isnan(few).all()
    above = circle + (0.05, 0.0, 0.0)  # beyond the slab's depth: nothing to close on
    assert np.isnan(contact_friction(above, out, np.zeros(3), np.eye(3), 0.02, -0.01, 0.01)).all()


def test_contact_friction_takes_the_normal_of_a_surface_that_runs_on_past_the_contact():
    """A tilted view through a top face: the face leaves the slab at its depth cut and runs
    on, so the contact is on the face and needs μ = cot α for a face at α to the approach
    (a rim would have been judged by its outline, which here is straight: μ = 0)."""
    alpha = np.deg2rad(40.0)
    u, v = np.meshgrid(np.arange(-0.04, 0.06, 0.002), np.arange(-0.03, 0.03, 0.002))
    u, v = u.ravel(), v.ravel()
    pts = np.column_stack([u * np.sin(alpha), u * np.cos(alpha), v])
    nrm = np.broadcast_to([-np.cos(alpha), np.sin(alpha), 0.0], pts.shape)
    mu = contact_friction(pts, nrm, np.zeros(3), np.eye(3), 0.02, -0.01, 0.01)
    assert mu[0] == pytest.approx(1.0 / np.tan(alpha), rel=0.02)


def test_skipped_seeds_score_zero_and_leave_the_others_unchanged(model, partial_box):
    pts, nrm = partial_box
    seeds = np.arange(0, len(pts), 13)
    ref = model.represent(pts, nrm, seeds)
    skip = np.arange(len(seeds)) % 3 == 0
    rep = model.represent(pts, nrm, seeds, skip=skip)
    np.testing.assert_array_equal(rep.scores[~skip], ref.scores[~skip])
    np.testing.assert_array_equal(rep.widths[~skip], ref.widths[~skip])
    np.testing.assert_array_equal(rep.views[~skip], ref.views[~skip])
    np.testing.assert_array_equal(rep.seed_index, ref.seed_index)
    assert not rep.scores[skip].any() and not rep.widths[skip].any()
    inward = -nrm[seeds[skip]] / np.linalg.norm(nrm[seeds[skip]], axis=1, keepdims=True)
    np.testing.assert_allclose(rep.views[skip], inward, atol=1e-6)
    assert ref.scores[skip].any()  # something real was left out
    with pytest.raises(ValueError, match="skip"):
        model.represent(pts, nrm, seeds, skip=skip[:-1])


def test_seeds_with_no_acceptable_view_are_not_computed(model, partial_box):
    # Accept only approaches within 30 degrees of straight down: the side faces' views
    # (inward normal horizontal, tilted by 25 degrees at most) all fail, the top face's pass.
    pts, nrm = partial_box
    seeds = np.arange(0, len(pts), 7)
    ref = model.represent(pts, nrm, seeds)
    calls = []

    def down(points, views):
        assert points.dtype == np.float32 and views.shape == points.shape
        calls.append(len(points))
        return views[:, 2] <= -np.cos(np.deg2rad(30.0))

    rep = model.represent(pts, nrm, seeds, approach_ok=down)
    assert calls == [len(seeds)] * model.num_views  # every candidate view asked once
    side = np.abs(nrm[seeds, 2]) < 0.1
    top = nrm[seeds, 2] > 0.9
    assert side.any() and top.any()
    assert not rep.scores[side].any() and ref.scores[side].any()
    np.testing.assert_array_equal(rep.scores[top], ref.scores[top])
    np.testing.assert_array_equal(rep.views[top], ref.views[top])
