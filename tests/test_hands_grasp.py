"""Width -> posture map, wrist placement in the grasp frame, and the sphere cover."""

from __future__ import annotations

import numpy as np
import pytest
from multigrasp.hands.hand import COVER_TOLERANCE, GraspConfiguration, get_hand
from multigrasp.hands.taxonomy import FINGER_SETS, WRAP_LEVELS

from multigrasp.errors import UnknownGraspTypeError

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
    assert cfg.feasible.all()
    pt, pf = hand.contact_points(cfg.q_preshape, c)
    gt, gf = _to_grasp(cfg, pt), _to_grasp(cfg, pf)
    gap = w + hand.clearance
    np.testing.assert_allclose(gt[:, 0], d, atol=2e-3)
    np.testing.assert_allclose(gf[:, 0], d, atol=2e-3)
    np.testing.assert_allclose(gt[:, 1], -gap / 2, atol=2e-3)  # thumb on -y
    np.testing.assert_allclose(gf[:, 1], gap / 2, atol=2e-3)
    np.testing.assert_allclose(gt[:, 2], 0, atol=2e-3)
    np.testing.assert_allclose(gf[:, 2], 0, atol=2e-3)
    R = cfg.wrist_in_grasp[:, :3, :3].astype(np.float64)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-5)
    # the closing posture brings the contacts closer along the closing axis y (signed: the
    # smallest pre-shapes of some types close past each other)
    pt2, pf2 = hand.contact_points(cfg.q_grasp, c)
    closing = _to_grasp(cfg, pf2)[:, 1] - _to_grasp(cfg, pt2)[:, 1]
    assert np.all(closing <= gap + 1e-4)
    assert np.all(
        closing[w > hand.type_width_range[c, 0] + 0.03]
        < gap[w > hand.type_width_range[c, 0] + 0.03] - 0.01
    )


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


def test_unused_fingers_curled_and_palm_offset():
    h = get_hand("inspire")
    C = len(h.grasp_types)
    c = np.arange(C)
    w = np.clip(0.03, h.type_width_range[:, 0] + 1e-3, h.type_width_range[:, 1] - 1e-3)
    cfg = h.grasp_configuration(c, w, np.full(C, 0.02))
    yaw = h.joint_names.index("thumb_yaw_joint")
    for g in h.grasp_types:
        for f in ("index", "middle", "ring", "little"):
            q = cfg.q_preshape[g.index, h.joint_names.index(f"{f}_proximal_joint")]
            if f in g.fingers:
                assert q < 1.47 - 1e-3
            else:
                assert q == pytest.approx(1.47)
        assert cfg.q_preshape[g.index, yaw] == pytest.approx(g.thumb_rotation)
    # palm-face centre in the grasp frame: behind the object, closer for deeper wraps
    palm = np.tile([0.0125, 0.0, 0.065], (C, 1))
    x = _to_grasp(cfg, palm)[:, 0]
    by_wrap = [x[[g.wrap == lv for g in h.grasp_types]].mean() for lv in range(4)]
    assert all(v < 0 for v in x)
    assert by_wrap == sorted(by_wrap)  # tip types hold the palm furthest back
    assert by_wrap[3] > -0.03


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
