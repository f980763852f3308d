"""The shapes a cell leaves on the plate (issue 22): bottles, open vessels, flat boxes and
scanned-like meshes at realistic sizes (multigrasp.sim.objects.CLEARING_CATEGORIES)."""

from __future__ import annotations

import numpy as np
import pytest

from multigrasp.sim import CATEGORIES, CLEARING_CATEGORIES, make_scene
from multigrasp.sim.objects import KINDS, make_object, stable_poses

N = 4  # objects per kind: enough to cover the ranges, fast enough for the default suite


def _objects(category: str, kind: str, seed: int = 7):
    rng = np.random.default_rng(seed)
    return [make_object(rng, category, kind) for _ in range(N)]


@pytest.mark.parametrize("category,kind", [(c, k) for c in CLEARING_CATEGORIES for k in KINDS[c]])
def test_clearing_shapes_are_watertight_single_bodies_with_convex_parts(category, kind):
    for obj in _objects(category, kind):
        m = obj.mesh
        assert m.is_watertight and m.is_volume and m.body_count == 1, obj.name
        assert np.allclose(m.center_mass, 0.0, atol=1e-6)
        assert obj.mass > 0 and obj.category == category and obj.name == f"{category}-{kind}"
        assert obj.convex_parts and all(p.is_convex for p in obj.convex_parts)
        # the parts cover the body: together at least as large as it, and within its hull
        assert sum(p.volume for p in obj.convex_parts) >= 0.95 * m.volume
        hull = m.convex_hull.bounds
        for p in obj.convex_parts:
            assert np.all(p.bounds[0] >= hull[0] - 2e-3) and np.all(p.bounds[1] <= hull[1] + 2e-3)


@pytest.mark.parametrize("kind", sorted(KINDS["bottle"]))
def test_bottles_are_5_to_8_cm_across_and_15_to_25_long_and_mostly_lie_down(kind):
    for obj in _objects("bottle", kind):
        thin, mid, long = np.sort(obj.mesh.extents)
        assert 0.05 - 1e-6 <= thin <= mid <= 0.08 + 1e-6, (obj.name, mid)
        assert 0.15 - 1e-6 <= long <= 0.25 + 1e-6, (obj.name, long)
        rot, prob = stable_poses(obj.mesh)
        height = np.array([np.ptp((obj.mesh.vertices @ r.T)[:, 2]) for r in rot])
        assert prob[height < mid + 0.005].sum() > 0.8  # on its side, as bottles end up


def test_bowls_and_cups_are_open_and_thin_walled():
    for obj in _objects("open", "bowl"):
        h, d, _ = np.sort(obj.mesh.extents)
        assert 0.10 - 1e-6 <= d <= 0.18 + 1e-6 and 0.04 - 1e-6 <= h <= 0.08 + 1e-6
        # the inside is empty: far less volume than the hull (a solid would be >= 0.9)
        assert obj.mesh.volume < 0.4 * obj.mesh.convex_hull.volume
    for obj in _objects("open", "cup"):
        d, _, h = np.sort(obj.mesh.extents)
        assert 0.048 <= d <= 0.09 + 1e-6 and 0.07 - 1e-6 <= h <= 0.12 + 1e-6
        assert obj.mesh.volume < 0.4 * obj.mesh.convex_hull.volume


def test_flat_boxes_fit_the_hands_span_across():
    for kind in KINDS["flat"]:
        for obj in _objects("flat", kind):
            thin, mid, long = np.sort(obj.mesh.extents)
            assert 0.01 - 1e-6 <= thin <= 0.04 + 1e-6
            assert 0.06 - 1e-6 <= mid <= 0.10 + 1e-6 and long <= 0.25 + 1e-6


def test_scanned_meshes_are_irregular():
    for kind in KINDS["scanned"]:
        for obj in _objects("scanned", kind):
            m = obj.mesh
            assert len(m.vertices) > 500  # a scan's dense triangulation
            assert 0.03 <= obj.size <= 0.18
            # not a primitive: the facets point every way (a box has 6 normals, a can ~26)
            assert len(np.unique(np.round(m.face_normals, 2), axis=0)) > 200


def test_clearing_categories_are_deterministic_and_leave_the_default_mix_alone():
    a = make_object(np.random.default_rng(3), "scanned", "lump")
    b = make_object(np.random.default_rng(3), "scanned", "lump")
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    # the default mix draws from the six mixed categories only
    assert not set(CLEARING_CATEGORIES) & set(CATEGORIES)
    cats = {make_object(np.random.default_rng(s)).category for s in range(40)}
    assert cats <= set(CATEGORIES)
    scene = make_scene(4, num_objects=6, categories=["open", "bottle"])
    assert {o.category for o in scene.objects} <= {"open", "bottle"}
