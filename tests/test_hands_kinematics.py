"""Forward kinematics, couplings and the actuator map."""

from __future__ import annotations

import numpy as np
import pytest

from multigrasp.hands.hand import get_hand

LENGTHS = {"index": 0.045, "middle": 0.048, "ring": 0.045, "little": 0.037}


@pytest.fixture(scope="module")
def hand():
    return get_hand("inspire")


def _q(hand, **vals) -> np.ndarray:
    q = np.zeros((1, len(hand.joint_names)))
    for k, v in vals.items():
        q[0, hand.joint_names.index(k)] = v
    return q


def test_shapes(hand):
    assert len(hand.joint_names) == 12 and len(hand.actuator_names) == 6
    T = hand.forward_kinematics(np.zeros((5, 12)))
    assert T.shape == (5, len(hand.link_names), 4, 4) and T.dtype == np.float32
    R = T[..., :3, :3]
    np.testing.assert_allclose(
        R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-5
    )


def test_open_fingers_extended_and_link_lengths(hand):
    T = hand.forward_kinematics(_q(hand))[0].astype(np.float64)
    li = hand.link_names.index
    for f, L in LENGTHS.items():
        prox, inter = T[li(f"{f}_proximal")], T[li(f"{f}_intermediate")]
        np.testing.assert_allclose(prox[:3, 2], [0, 0, 1], atol=1e-9)  # pointing along +z
        np.testing.assert_allclose(inter[:3, 2], [0, 0, 1], atol=1e-9)
        assert np.linalg.norm(inter[:3, 3] - prox[:3, 3]) == pytest.approx(0.0321)
        tip = inter[:3, 3] + inter[:3, 2] * L  # capsule end + radius reaches the tip
        a, b, r = hand.capsules(_q(hand))
        assert tip[2] == pytest.approx(prox[2, 3] + 0.0321 + L)
    # thumb segment lengths 56.0 / 22.7 / 24.6 mm
    tp, ti, td = (T[li(n)][:3, 3] for n in ("thumb_proximal", "thumb_intermediate", "thumb_distal"))
    assert np.linalg.norm(ti - tp) == pytest.approx(0.056)
    assert np.linalg.norm(td - ti) == pytest.approx(0.0227)
    a, b, r = hand.capsules(_q(hand))
    k = [i for i, ln in enumerate(hand._cap_link) if hand.link_names[ln] == "thumb_distal"][0]
    assert np.linalg.norm(b[0, k] - td) + r[k] == pytest.approx(0.0246, abs=1e-6)


def test_curling_moves_toward_palm_normal(hand):
    T = hand.forward_kinematics(_q(hand, index_proximal_joint=1.0))[0]
    d = T[hand.link_names.index("index_proximal")][:3, 2]
    assert d[0] == pytest.approx(np.sin(1.0), abs=1e-6) and d[2] == pytest.approx(
        np.cos(1.0), abs=1e-6
    )


def test_couplings(hand):
    from multigrasp.hands.kinematics import apply_couplings

    p = np.linspace(0, 1.47, 7)
    q = np.zeros((7, 12))
    q[:, hand.joint_names.index("middle_proximal_joint")] = p
    q[:, hand.joint_names.index("thumb_pitch_joint")] = p * 0.6 / 1.47
    qc = apply_couplings(hand.chain, q)
    expect = np.clip(1.06399 * p - 0.04545, 0, 1.5186)
    np.testing.assert_allclose(qc[:, hand.joint_names.index("middle_intermediate_joint")], expect)
    pitch = p * 0.6 / 1.47
    np.testing.assert_allclose(
        qc[:, hand.joint_names.index("thumb_intermediate_joint")], np.minimum(1.334 * pitch, 0.8)
    )
    np.testing.assert_allclose(
        qc[:, hand.joint_names.index("thumb_distal_joint")], np.minimum(0.667 * pitch, 0.4)
    )


def test_actuator_map(hand):
    open_q = _q(hand)
    np.testing.assert_allclose(hand.joints_to_actuators(open_q), [[1000] * 6])
    closed = hand.actuators_to_joints(np.zeros((1, 6)))
    ji = hand.joint_names.index
    assert closed[0, ji("index_proximal_joint")] == pytest.approx(1.47)
    assert closed[0, ji("thumb_pitch_joint")] == pytest.approx(0.6)
    assert closed[0, ji("thumb_yaw_joint")] == pytest.approx(1.308)
    half = hand.actuators_to_joints(np.full((1, 6), 500.0))
    assert half[0, ji("little_proximal_joint")] == pytest.approx(0.735)
    rng = np.random.default_rng(0)
    u = rng.uniform(0, 1000, (50, 6))
    np.testing.assert_allclose(hand.joints_to_actuators(hand.actuators_to_joints(u)), u, atol=0.05)
    # device order: the first register is the little finger
    q = _q(hand, little_proximal_joint=1.47)
    assert hand.joints_to_actuators(q)[0].tolist() == [0, 1000, 1000, 1000, 1000, 1000]
