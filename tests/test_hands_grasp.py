"""Width -> posture map, wrist placement in the grasp frame, and the sphere cover."""

from __future__ import annotations

import numpy as np
import pytest

from multigrasp.errors import UnknownGraspTypeError
from multigrasp.hands.hand import COVER_TOLERANCE, GraspConfiguration, get_hand
from multigrasp.hands.taxonomy import FINGER_SETS, WRAP_LEVELS

DEPTHS = np.array([0.01, 0.02, 0.03, 0.04, 0.05])


@pytest.fixture(scope="module", params=["inspire", "parallel_jaw"])
def hand(request):
    return get_hand(request.param)


def _to_grasp(cfg: GraspConfiguration, p: np.ndarray) -> np.ndarray:
    W = cfg.wrist_in_grasp.astype(np.float64)
    return np.einsum("kij,kj->ki", W[:, :3, :3], p) + W[:, :3, 3]


def test_taxonomy_and_type_index():
    h = get_hand("inspire")
    assert len(h.grasp_types) == 16
    names = [g.name for g in h.grasp_types]
    assert names[0] == "pinch_tip" and names[-1] == "thumb4_wrap"
    for g in h.grasp_types:
        assert g.fingers[0] == "thumb"
        assert g.opposing == FINGER_SETS[g.name.split("_")[0]]
        assert WRAP_LEVELS[g.wrap] == g.name.split("_")[1]
        assert h.type_index(g.name) == h.type_index(g.index) == g.index
    assert h.type_index(np.int64(3)) == 3
    for bad in ("fist", 16, -1):
        with pytest.raises(UnknownGraspTypeError):
            h.type_index(bad)
    with pytest.raises(UnknownGraspTypeError):
        h.grasp_configuration(np.array([99]), np.array([0.03]), np.array([0.02]))
    assert get_hand("inspire") is h  # cached


def test_contacts_at_depth_and_width(hand):
    C = len(hand.grasp_types)
    c, w, d = [], [], []
    for t in range(C):
        lo, hi = hand.type_width_range[t]
        for width in np.linspace(max(lo, 0.0) + 1e-3, hi - 1e-3, 6):
            for depth in DEPTHS:
                c.append(t), w.append(width), d.append(depth)
    c, w, d = np.array(c), np.array(w), np.array(d)
    cfg = hand.grasp_configuration(c, w, d)
    K, J = len(c), len(hand.joint_names)
    assert cfg.q_preshape.shape == cfg.q_grasp.shape == (K, J)
    assert cfg.wrist_in_grasp.shape == (K, 4, 4) and cfg.q_preshape.dtype == np.float32
    # the width is always reachable; flat-topped clearance limits the depth (max_depth)
    assert np.all(cfg.max_depth > -np.inf)
    np.testing.assert_array_equal(cfg.feasible, d <= cfg.max_depth)
    pt, pf = hand.contact_points(cfg.q_preshape, c)
    gt, gf = _to_grasp(cfg, pt), _to_grasp(cfg, pf)
    gap = w + hand.clearance
    np.testing.assert_allclose(gt[:, 0], d, atol=2e-3)
    np.testing.assert_allclose(gf[:, 0], d, atol=2e-3)
    # the pre-shape may open wider than width + clearance (up to 2 cm + one table step),
    # symmetrically about the grasp point; thumb on -y
    np.testing.assert_allclose(gt[:, 1], -gf[:, 1], atol=2e-3)
    assert np.all(gf[:, 1] - gt[:, 1] >= gap - 2e-3)
    assert np.all(gf[:, 1] - gt[:, 1] <= gap + 0.021 + 2e-3)
    np.testing.assert_allclose(gt[:, 2], 0, atol=2e-3)
    np.testing.assert_allclose(gf[:, 2], 0, atol=2e-3)
    R = cfg.wrist_in_grasp[:, :3, :3].astype(np.float64)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-5)
    # the closing posture brings the contacts closer along the closing axis y (signed: the
    # smallest pre-shapes of some types close past each other)
    pt2, pf2 = hand.contact_points(cfg.q_grasp, c)
    closing = _to_grasp(cfg, pf2)[:, 1] - _to_grasp(cfg, pt2)[:, 1]
    opened = gf[:, 1] - gt[:, 1]
    assert np.all(closing <= opened + 1e-4)
    wide = w > hand.type_width_range[c, 0] + 0.03
    assert np.all(closing[wide] < gap[wide] - 0.01)


def test_infeasible_widths_flagged(hand):
    C = len(hand.grasp_types)
    c = np.arange(C)
    assert not hand.grasp_configuration(c, np.full(C, 0.2), np.full(C, 0.02)).feasible.any()
    lo = hand.type_width_range[:, 0]
    too_small = lo - 0.005
    cfg = hand.grasp_configuration(c, too_small, np.full(C, 0.02))
    assert not cfg.feasible.any()
    assert hand.grasp_configuration(c, np.full(C, np.nan), np.full(C, 0.02)).feasible.sum() == 0
    assert hand.type_width_range[:, 1].max() >= 0.095  # the hand opens to about 0.10 m


def test_unused_fingers_tucked_behind_the_palm():
    h = get_hand("inspire")
    C = len(h.grasp_types)
    c = np.arange(C)
    w = np.clip(0.03, h.type_width_range[:, 0] + 1e-3, h.type_width_range[:, 1] - 1e-3)
    cfg = h.grasp_configuration(c, w, np.full(C, 0.02))
    yaw = h.joint_names.index("thumb_yaw_joint")
    a, b, r = (x.astype(np.float64) for x in h.capsules(cfg.q_preshape))
    bc, _, bh = (x.astype(np.float64) for x in h.boxes(cfg.q_preshape))
    palm = h.link_names.index("palm")
    W = cfg.wrist_in_grasp.astype(np.float64)

    def gx(p):  # grasp-frame x of wrist-frame points (K, N, 3)
        return np.einsum("kj,knj->kn", W[:, 0, :3], p) + W[:, 0, None, 3]

    ends_x = np.concatenate([gx(a), gx(b)], 1) + np.r_[r, r][None]  # (K, 2Nc) deepest x
    ends_link = np.r_[h._cap_link, h._cap_link]
    palm_x = ends_x[:, ends_link == palm].max(1)
    for g in h.grasp_types:
        k = g.index
        assert cfg.q_preshape[k, yaw] == pytest.approx(g.thumb_rotation)
        for f in ("index", "middle", "ring", "little"):
            if f in g.fingers:
                continue
            links = [h.link_names.index(f"{f}_{s}") for s in ("proximal", "intermediate")]
            top = ends_x[k, np.isin(ends_link, links)].max()
            # a feasible grasp keeps the unused fingers, like the palm, above the object's top
            # (x <= -5 mm over the whole closing plane, not only over the object's footprint)
            if cfg.feasible[k]:
                assert top <= -0.005 + 1e-4, (g.name, f)
        if cfg.feasible[k]:
            assert palm_x[k] <= -0.005 + 1e-4
    assert cfg.feasible.sum() >= 8
    assert len(bh) == 1 and np.all(gx(bc)[cfg.feasible] < 0)  # palm box behind the object


def _capsule_samples(a, b, r, rng, n):
    t = rng.uniform(0, 1, (n, 1))
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return a + t * (b - a) + v * r * rng.uniform(0, 1, (n, 1)) ** (1 / 3)


def _dist_to_union(p, caps, boxes):
    """Distance (m) from points p (N, 3) to the union of capsules and boxes (0 inside)."""
    a, b, r = caps
    ab = b - a
    t = np.clip(np.einsum("nci,ci->nc", p[:, None] - a, ab) / np.sum(ab * ab, 1).clip(1e-12), 0, 1)
    dc = np.linalg.norm(p[:, None] - (a + t[..., None] * ab), axis=2) - r
    c, R, h = boxes
    if len(h):
        loc = np.einsum("bji,nbj->nbi", R, p[:, None] - c)
        db = np.linalg.norm(np.maximum(np.abs(loc) - h, 0), axis=2)
        dc = np.concatenate([dc, db], 1)
    return np.maximum(dc.min(1), 0)


def test_sphere_cover_conservative_and_tight(hand):
    rng = np.random.default_rng(1)
    C = len(hand.grasp_types)
    c = rng.integers(0, C, 3)
    cfg = hand.grasp_configuration(c, np.full(3, 0.04), np.full(3, 0.02))
    q = np.concatenate([cfg.q_preshape, cfg.q_grasp])
    centers, radii = hand.sphere_cover(q)
    assert centers.shape == (len(q), len(radii), 3)
    if hand.name == "inspire":
        assert len(radii) <= 120
    a, b, r = (x.astype(np.float64) for x in hand.capsules(q))
    bc, bR, bh = (x.astype(np.float64) for x in hand.boxes(q))
    for k in range(len(q)):
        pts = [_capsule_samples(a[k, i], b[k, i], r[i], rng, 300) for i in range(len(r))]
        for i in range(len(bh)):
            u = rng.uniform(-1, 1, (3000, 3))
            u[:1000, 0] = np.sign(u[:1000, 0])  # faces and edges too
            u[1000:2000, 1:] = np.sign(u[1000:2000, 1:])
            pts.append(bc[k, i] + (u * bh[i]) @ bR[k, i].T)
        pts = np.concatenate(pts)
        d = np.linalg.norm(pts[:, None] - centers[k][None].astype(np.float64), axis=2)
        assert np.all((d - radii).min(1) <= 1e-6), "a point of the hand is outside every sphere"
        v = rng.normal(size=(len(radii), 40, 3))
        v /= np.linalg.norm(v, axis=2, keepdims=True)
        surf = (centers[k][:, None] + v * radii[:, None, None]).reshape(-1, 3).astype(np.float64)
        out = _dist_to_union(surf, (a[k], b[k], r), (bc[k], bR[k], bh))
        assert out.max() <= 0.002, f"sphere pokes {out.max() * 1e3:.2f} mm outside the hand"
        assert out.max() <= COVER_TOLERANCE + 1e-5


def test_parallel_jaw_through_same_api():
    h = get_hand("parallel_jaw")
    assert len(h.grasp_types) == 1 and h.grasp_types[0].name == "parallel"
    assert h.actuator_names == ["jaw"] and h.max_width == pytest.approx(0.10)
    cfg = h.grasp_configuration(np.zeros(3, int), np.array([0.0, 0.05, 0.1]), np.full(3, 0.03))
    assert cfg.feasible.all()
    u = h.joints_to_actuators(cfg.q_preshape)
    np.testing.assert_allclose(u[:, 0], [0.01, 0.06, 0.11], atol=1e-6)  # device unit = opening
    # the jaws approach straight: the wrist sits on the grasp x axis, behind the object
    np.testing.assert_allclose(cfg.wrist_in_grasp[:, 1:3, 3], 0, atol=1e-6)
    assert np.all(cfg.wrist_in_grasp[:, 0, 3] < -0.08)


def test_inline_profile_dict():
    import yaml

    from multigrasp.hands.profile import PROFILE_DIR

    d = yaml.safe_load((PROFILE_DIR / "parallel_jaw.yaml").read_text())
    d["name"] = "my_jaw"
    h = get_hand(d)
    assert h.name == "my_jaw" and len(h.grasp_types) == 1


def test_inspire_declares_the_default_taxonomy():
    from multigrasp.hands.profile import load_profile
    from multigrasp.hands.taxonomy import default_taxonomy

    p = load_profile("inspire")
    rot = {g.name.split("_")[0]: g.thumb_rotation for g in p.grasp_types}
    appr = tuple(p.grasp_types[4 * w].approach_angle for w in range(4))
    declared = [g.model_dump(exclude={"open", "closed"}) for g in p.grasp_types]
    assert declared == default_taxonomy(rot, appr)


W_GRID = (0.02, 0.03, 0.05, 0.07, 0.09)


def _hand_samples(h, q, rng, n=300):
    """Random points (K, N, 3) inside the posed capsules and boxes, wrist frame."""
    a, b, r = (x.astype(np.float64) for x in h.capsules(q))
    bc, bR, bh = (x.astype(np.float64) for x in h.boxes(q))
    pts = []
    for i in range(len(r)):
        t = rng.uniform(0, 1, (n, 1))
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        rad = r[i] * rng.uniform(0, 1, (n, 1)) ** (1 / 3)
        pts.append(a[:, i, None] + t * (b[:, i, None] - a[:, i, None]) + v * rad)
    for i in range(len(bh)):
        u = rng.uniform(-1, 1, (5 * n, 3))
        pts.append(bc[:, i, None] + (u * bh[i]) @ np.swapaxes(bR[:, i], 1, 2))
    return np.concatenate(pts, 1)


def test_feasible_preshapes_clear_a_flat_topped_block():
    """Acceptance: every feasible (type, width, depth) keeps the pre-shaped hand out of a 4 cm
    long block of the object's width under the grasp point, except at the two contacts."""
    h = get_hand("inspire")
    rng = np.random.default_rng(0)
    C = len(h.grasp_types)
    c = np.repeat(np.arange(C), len(W_GRID) * len(DEPTHS))
    w = np.tile(np.repeat(W_GRID, len(DEPTHS)), C)
    d = np.tile(DEPTHS, C * len(W_GRID))
    cfg = h.grasp_configuration(c, w, d)
    f = np.flatnonzero(cfg.feasible)
    assert len(f) > 0
    W = cfg.wrist_in_grasp[f].astype(np.float64)
    P = _hand_samples(h, cfg.q_preshape[f], rng)
    G = np.einsum("kij,knj->kni", W[:, :3, :3], P) + W[:, None, :3, 3]
    pt, pf = h.contact_points(cfg.q_preshape[f], c[f])
    gt = np.einsum("kij,kj->ki", W[:, :3, :3], pt) + W[:, :3, 3]
    gf = np.einsum("kij,kj->ki", W[:, :3, :3], pf) + W[:, :3, 3]
    inside = (
        (np.abs(G[..., 1]) < w[f, None] / 2)
        & (np.abs(G[..., 2]) < 0.02)
        & (G[..., 0] > 0)
        & (G[..., 0] < d[f, None])
    )
    near = (np.linalg.norm(G - gt[:, None], axis=2) < 0.003) | (
        np.linalg.norm(G - gf[:, None], axis=2) < 0.003
    )
    bad = np.flatnonzero((inside & ~near).any(1))
    assert len(bad) == 0, [(h.grasp_types[c[f[k]]].name, w[f[k]], d[f[k]]) for k in bad]


def test_flat_top_clearance_leaves_enough_types():
    h = get_hand("inspire")
    C = len(h.grasp_types)
    cfg = h.grasp_configuration(np.arange(C), np.full(C, 0.04), np.full(C, 0.02))
    assert cfg.feasible.sum() >= 8
    tip_pad = [g.index for g in h.grasp_types if g.wrap <= 1]
    for width in (0.02, 0.03, 0.04, 0.05):
        for depth in (0.01, 0.02, 0.03):
            ok = h.grasp_configuration(np.array(tip_pad), width, depth).feasible
            assert ok.any(), (width, depth)


def test_flat_top_tip_or_pad_up_to_8cm():
    h = get_hand("inspire")
    tip_pad = [g.index for g in h.grasp_types if g.wrap <= 1]
    for width in (0.06, 0.07, 0.08):
        for depth in (0.01, 0.02, 0.03) if width < 0.08 else (0.01, 0.02):
            ok = h.grasp_configuration(np.array(tip_pad), width, depth).feasible
            assert ok.any(), (width, depth)


@pytest.mark.xfail(
    strict=True,
    reason="geometry, not search: at 8 cm the hand is near its widest opening and every "
    "tip/pad pre-shape found (grid + per-finger/thumb-rotation search, and a random + local "
    "search over all 6 actuators) leans into the slab above ~2.4 cm depth",
)
def test_flat_top_tip_or_pad_8cm_at_3cm():
    h = get_hand("inspire")
    tip_pad = [g.index for g in h.grasp_types if g.wrap <= 1]
    assert h.grasp_configuration(np.array(tip_pad), 0.08, 0.03).feasible.any()


def test_preshape_table_cache():
    """The shipped table matches the profile (else ``python -m multigrasp.hands.build``), and
    a loaded table equals a freshly built one."""
    from multigrasp.hands.hand import Hand
    from multigrasp.hands.profile import load_profile

    for name in ("inspire", "parallel_jaw"):
        h = get_hand(name)
        assert h.table_cache_path().is_file(), "run python -m multigrasp.hands.build"
    built = Hand(load_profile("parallel_jaw"), use_cache=False)
    loaded = Hand(load_profile("parallel_jaw"))
    for k in ("q", "mid", "R", "depth", "roll", "tuck"):
        np.testing.assert_allclose(getattr(loaded, f"_tab_{k}"), getattr(built, f"_tab_{k}"))
    d = load_profile("parallel_jaw").model_dump()
    d["clearance"] = 0.011
    other = Hand(load_profile(d))  # no table for this content: built, not loaded
    assert other.table_key() != loaded.table_key()
    assert not other.table_cache_path().is_file()


def test_grasp_configuration_is_fast():
    import time

    h = get_hand("inspire")
    rng = np.random.default_rng(0)
    K = 2000
    c, w, d = rng.integers(0, 16, K), rng.uniform(0.01, 0.09, K), rng.choice(DEPTHS, K)
    h.grasp_configuration(c, w, d)
    t = time.perf_counter()
    for _ in range(5):
        h.grasp_configuration(c, w, d)
    assert (time.perf_counter() - t) / 5 < 0.015


def test_feasibility_at_the_depth_axis_is_the_cellwise_lookup():
    from multigrasp.hands.feasibility import FeasibilityTable

    table = FeasibilityTable(get_hand("inspire"))
    rng = np.random.default_rng(2)
    widths = (rng.random((50, 12, 5)) * 0.12).astype(np.float32)
    depths = np.array([0.01, 0.02, 0.03, 0.04, 0.05], np.float32)
    cellwise = table.feasible(widths, np.broadcast_to(depths, widths.shape))
    assert 0 < cellwise.mean() < 1
    np.testing.assert_array_equal(table.feasible_at_depths(widths, depths), cellwise)
