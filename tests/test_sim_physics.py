"""MuJoCo physics of grasp trials (multigrasp.sim.mjcf / physics / trial): the physics must mean
something: closing on air fails, too heavy slips, a centred grasp holds, released objects fall,
obstacles block the approach, and the MJCF is the planner's geometry."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from multigrasp.hands import kinematics as kin
from multigrasp.hands.hand import get_hand
from multigrasp.sim.camera import DepthCamera, look_at
from multigrasp.sim.mjcf import finger_torque_limits, hand_mjcf
from multigrasp.sim.objects import SimObject
from multigrasp.sim.physics import SimWorld
from multigrasp.sim.scenes import Scene, make_scene, make_table
from multigrasp.sim.trial import TrialGrasp, run_trial

CUBE = 0.05  # m


@pytest.fixture(scope="module")
def inspire():
    return get_hand("inspire")


@pytest.fixture(scope="module")
def jaw():
    return get_hand("parallel_jaw")


def _box_object(extents, mass, friction=0.8) -> SimObject:
    m = trimesh.creation.box(extents=np.asarray(extents, float))
    return SimObject(m, "box", "toy", float(mass), float(friction), [m.copy()])


def _scene(objects: list[tuple[SimObject, tuple[float, float]]]) -> Scene:
    """Boxes resting on the table at the given (x, y) (m), a camera 0.6 m above."""
    objs, poses = [], []
    for o, (x, y) in objects:
        T = np.eye(4)
        T[:3, 3] = (x, y, o.mesh.extents[2] / 2)
        objs.append(o)
        poses.append(T)
    cam = DepthCamera(pose=look_at((0.0, 0.0, 0.6), (0.0, 0.0, 0.0), up=(1.0, 0.0, 0.0)))
    return Scene(objs, poses, make_table(), cam, 0)


def _top_down(hand, type_name: str, width: float, depth: float, top) -> TrialGrasp:
    """A top-down grasp (approach -z, closing +y world) at the point ``top`` (3,) m, in the
    world frame (pass camera_pose = identity), pre-grasp 10 cm back along the approach."""
    c = hand.type_index(type_name)
    cfg = hand.grasp_configuration(np.array([c]), np.array([width]), np.array([depth]))
    assert cfg.feasible[0]
    x, y = np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])
    G = np.eye(4)
    G[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
    G[:3, 3] = top
    W = G @ cfg.wrist_in_grasp[0].astype(np.float64)
    P = W.copy()
    P[:3, 3] -= 0.10 * x
    return TrialGrasp(W, P, cfg.q_preshape[0], cfg.q_grasp[0])


def _cube_trial(hand, type_name="tripod_tip", mass=0.1, seed=0, extra=(), at=(0.0, 0.0)):
    world = SimWorld(_scene([(_box_object((CUBE,) * 3, mass), at), *extra]), hand)
    world.settle()
    g = _top_down(hand, type_name, CUBE, 0.02, np.array([0.0, 0.0, CUBE]))
    r = run_trial(world, g, np.eye(4), hand, np.random.default_rng(seed))
    return world, r


# ------------------------------------------------------------------ the MJCF is the profile


@pytest.mark.parametrize("name", ["inspire", "parallel_jaw"])
def test_mjcf_fk_matches_hand_capsules(name):
    hand = get_hand(name)
    m = mujoco.MjModel.from_xml_string(hand_mjcf(hand))
    d = mujoco.MjData(m)
    ch = hand.chain
    assert m.nu == len(hand.actuator_names) + 6  # finger servos + the wrist's six
    assert m.neq == int((~ch.actuated).sum())  # one equality per coupling
    rng = np.random.default_rng(1)
    q = kin.apply_couplings(ch, rng.uniform(ch.lower, ch.upper, (6, len(hand.joint_names))))
    q[0] = ch.open
    a, b, _ = hand.capsules(q)
    bc, bR, _ = hand.boxes(q)
    qadr = [m.jnt_qposadr[m.joint(f"hand/{j}").id] for j in hand.joint_names]
    names = [(ln.name, n) for ln in hand.profile.links for n in range(len(ln.capsules))]
    bnames = [(ln.name, n) for ln in hand.profile.links for n in range(len(ln.boxes))]
    worst = 0.0
    for k in range(len(q)):
        d.qpos[:] = 0.0
        d.qpos[3] = 1.0  # the wrist free joint at the origin, identity
        d.qpos[qadr] = q[k]
        mujoco.mj_kinematics(m, d)
        for n, (ln, i) in enumerate(names):
            g = m.geom(f"hand/{ln}_c{i}").id
            c, z, h = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)[:, 2], m.geom_size[g, 1]
            ends = np.stack([c - h * z, c + h * z])
            e = min(
                max(np.linalg.norm(ends[0] - a[k, n]), np.linalg.norm(ends[1] - b[k, n])),
                max(np.linalg.norm(ends[1] - a[k, n]), np.linalg.norm(ends[0] - b[k, n])),
            )
            worst = max(worst, e)
        for n, (ln, i) in enumerate(bnames):
            g = m.geom(f"hand/{ln}_b{i}").id
            worst = max(worst, float(np.linalg.norm(d.geom_xpos[g] - bc[k, n])))
            # box axes agree up to the sign of each axis (a box is symmetric)
            dots = np.abs(np.sum(d.geom_xmat[g].reshape(3, 3) * bR[k, n], axis=0))
            assert np.all(dots > 1 - 1e-5)
    assert worst < 1e-3


def test_finger_force_limits_from_profile(inspire, jaw):
    lim = finger_torque_limits(inspire)
    # 10 N at a fingertip 5..16 cm from its joint (couplings included)
    assert np.all((lim > 0.3) & (lim < 1.6))
    assert finger_torque_limits(jaw)[0] == pytest.approx(2 * 40.0)  # one motor, two jaws


# ------------------------------------------------------------------ world


def test_released_object_falls_freely_and_lands(inspire):
    cube = _box_object((CUBE,) * 3, 0.2)
    world = SimWorld(_scene([(cube, (0.0, 0.0))]), inspire)
    a = world.object_qpos[0]
    world.data.qpos[a + 2] = 0.5
    mujoco.mj_forward(world.model, world.data)
    world.step(round(0.2 / world.timestep))  # 0.2 s of free fall: z drops g t² / 2
    z = world.object_poses()[0][2, 3]
    # semi-implicit Euler lags the exact fall by g·t·dt/2 (a few mm at 4 ms)
    lag = 0.5 * 9.81 * 0.2 * world.timestep
    assert z == pytest.approx(0.5 - 0.5 * 9.81 * 0.2**2 + lag, abs=0.001)
    world.settle(max_time=2.0)
    assert abs(world.lowest_points()[0]) < 0.002  # resting on the table top
    assert world.healthy()


def test_settle_keeps_scene_and_remove(inspire):
    scene = make_scene(3, num_objects=3)
    world = SimWorld(scene, inspire)
    world.settle(max_time=1.0)
    moved = [
        np.linalg.norm(p[:3, 3] - q[:3, 3])
        for p, q in zip(world.object_poses(), scene.poses, strict=True)
    ]
    assert max(moved) < 0.01  # the settled scene is the rendered one
    world.remove(1)
    world.settle(max_time=0.5)
    assert world.removed[1] and world.object_poses()[1][2, 3] < -5.0
    assert world.healthy()


# ------------------------------------------------------------------ trials


def test_centred_tripod_on_cube_succeeds(inspire):
    world, r = _cube_trial(inspire, "tripod_tip")
    assert r.success and r.reason == "ok" and r.object_index == 0
    assert world.lowest_points()[0] > 0.15  # lifted ~0.2 m with the hand
    assert r.info["max_penetration"] < 0.006  # soft contacts: the pads squeeze in by mm
    # open the hand in mid-air: the cube drops back onto the table
    world.data.ctrl[world.finger_act] = inspire.chain.open[world.act_joint]
    world.step(round(1.0 / world.timestep))
    assert world.lowest_points()[0] < 0.005


@pytest.mark.parametrize("type_name", ["thumb3_tip", "thumb4_tip", "pinch_tip"])
def test_other_tip_types_hold_cube(inspire, type_name):
    _, r = _cube_trial(inspire, type_name)
    assert r.success, r


def test_parallel_jaw_holds_cube(jaw):
    _, r = _cube_trial(jaw, "parallel")
    assert r.success, r


def test_closing_on_air_fails(inspire):
    _, r = _cube_trial(inspire, "tripod_tip", at=(0.3, 0.25))  # the cube is elsewhere
    assert not r.success and r.reason == "empty" and r.object_index == -1


def test_too_heavy_object_slips(inspire):
    world, r = _cube_trial(inspire, "thumb3_tip", mass=5.0)  # 49 N >> 10 N fingers' friction
    assert not r.success and r.reason == "dropped"
    assert world.lowest_points()[0] < 0.01  # it stayed on the table


def test_obstacle_blocks_the_approach(inspire):
    # a tall box under the descending palm (clear of the cube and of the pre-grasp hand)
    box = _box_object((0.06, 0.10, 0.14), 1.0)
    world, r = _cube_trial(inspire, "tripod_tip", extra=[(box, (-0.07, -0.02))])
    assert not r.success and r.reason == "blocked"
    assert r.info["wrist_error"] > 0.03  # stopped on the box, did not pass through it
    assert r.info["max_penetration"] < 0.006  # soft contacts: the pads squeeze in by mm
    assert np.allclose(world.object_poses()[1][:3, 3], (-0.07, -0.02, 0.07), atol=0.005)


def test_same_seed_same_outcome(inspire):
    w1, r1 = _cube_trial(inspire, "tripod_tip", seed=5)
    w2, r2 = _cube_trial(inspire, "tripod_tip", seed=5)
    assert (r1.success, r1.reason, r1.object_index, r1.sim_time) == (
        r2.success, r2.reason, r2.object_index, r2.sim_time,
    )  # fmt: skip
    assert np.array_equal(w1.object_poses()[0], w2.object_poses()[0])
    # trials on one world restart from its settled state
    r3 = run_trial(
        w1,
        _top_down(inspire, "tripod_tip", CUBE, 0.02, np.array([0.0, 0.0, CUBE])),
        np.eye(4),
        inspire,
        np.random.default_rng(5),
    )
    assert np.array_equal(w1.object_poses()[0], w2.object_poses()[0])
    assert r3.success == r1.success


def test_camera_frame_grasp(inspire):
    """The same grasp expressed in a camera frame gives the same trial."""
    world = SimWorld(_scene([(_box_object((CUBE,) * 3, 0.1), (0.0, 0.0))]), inspire)
    world.settle()
    g = _top_down(inspire, "tripod_tip", CUBE, 0.02, np.array([0.0, 0.0, CUBE]))
    cam = world.scene.camera.pose
    inv = np.linalg.inv(cam)
    gc = TrialGrasp(inv @ g.wrist, inv @ g.pregrasp, g.q_preshape, g.q_grasp)
    r = run_trial(world, gc, cam, inspire, np.random.default_rng(0))
    assert r.success


def _random_trials(hand, n: int, seed: int):
    """n random grasps (random type, width, depth, yaw, slight tilt) aimed at random objects
    of random scenes; returns the results."""
    rng = np.random.default_rng(seed)
    out = []
    n_types = len(hand.grasp_types)
    for s in range(n // 5 + 1):
        world = SimWorld(make_scene(100 + s, num_objects=3), hand)
        world.settle()
        for _ in range(5):
            if len(out) == n:
                return out
            i = int(rng.integers(world.n_objects))
            com = world.object_poses()[i][:3, 3]
            top = np.array([com[0], com[1], world.scene.meshes_world()[i].bounds[1, 2]])
            c = int(rng.integers(n_types))
            width = float(rng.uniform(0.02, 0.08))
            cfg = hand.grasp_configuration(np.array([c]), np.array([width]), np.array([0.02]))
            yaw, tilt = rng.uniform(-np.pi, np.pi), rng.uniform(-0.3, 0.3)
            x = np.array([np.sin(tilt), 0.0, -np.cos(tilt)])
            y = np.array([np.cos(yaw), np.sin(yaw), 0.0])
            y -= (y @ x) * x
            y /= np.linalg.norm(y)
            G = np.eye(4)
            G[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
            G[:3, 3] = top
            W = G @ cfg.wrist_in_grasp[0].astype(np.float64)
            P = W.copy()
            P[:3, 3] -= 0.1 * x
            g = TrialGrasp(W, P, cfg.q_preshape[0], cfg.q_grasp[0])
            out.append(run_trial(world, g, np.eye(4), hand, rng))
    return out


def test_random_trials_stay_stable(inspire):
    res = _random_trials(inspire, 30, seed=0)
    assert len(res) == 30
    reasons = {r.reason for r in res}
    assert "unstable" not in reasons, reasons
    assert all(np.isfinite(r.sim_time) for r in res)
    assert any(r.success for r in res)  # not everything fails
    wall = np.array([r.wall_time for r in res])
    assert np.median(wall) < 0.5  # generous bound for a loaded CI machine (typ. ~0.05 s)


@pytest.mark.slow
def test_planner_grasps_run_in_sim(inspire):
    """End to end: render, plan (camera frame), execute; some planned grasps hold."""
    from multigrasp.planning.planner import Planner

    planner, results = Planner(), []
    for s in range(3):
        scene = make_scene(s, num_objects=5)
        cloud = scene.render()
        plan = planner.plan(cloud.points, camera_pose=cloud.camera_pose, mode="explore", seed=s,
                            top_k=5)  # fmt: skip
        world = SimWorld(scene, inspire)
        world.settle()
        for k in range(len(plan.grasps)):
            g = TrialGrasp.from_rows(plan.grasps, k)
            results.append(
                run_trial(world, g, cloud.camera_pose, inspire, np.random.default_rng(k))
            )
    assert results and "unstable" not in {r.reason for r in results}
    assert sum(r.success for r in results) >= len(results) // 3
