"""Procedural objects, depth camera and table-top scenes (multigrasp.sim)."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
import trimesh
from scipy.spatial import ConvexHull

from multigrasp.sim import (
    CATEGORIES,
    DepthCamera,
    DepthNoise,
    depth_to_cloud,
    load_objects,
    look_at,
    make_object,
    make_scene,
    make_table,
    stable_poses,
)
from multigrasp.sim.objects import KINDS, MAX_SIZE, MIN_SIZE

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def scenes():
    return {s: make_scene(s) for s in SEEDS}


@pytest.fixture(scope="module")
def clouds(scenes):
    return {s: sc.render() for s, sc in scenes.items()}


def _distances(meshes: list[trimesh.Trimesh], points: np.ndarray) -> np.ndarray:
    """Unsigned distance (m) from (N,3) points to the union of meshes."""
    scene = o3d.t.geometry.RaycastingScene()
    for m in meshes:
        scene.add_triangles(
            o3d.core.Tensor(m.vertices.astype(np.float32)),
            o3d.core.Tensor(m.faces.astype(np.uint32)),
        )
    return scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()


# --- objects ---------------------------------------------------------------------------------


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_category_makes_watertight_objects_in_size_range(category):
    rng = np.random.default_rng(123)
    thin = []
    for kind in KINDS[category]:
        for _ in range(4):
            obj = make_object(rng, category, kind)
            m = obj.mesh
            assert m.is_watertight and m.is_volume, obj.name
            assert m.body_count == 1, obj.name
            assert MIN_SIZE - 1e-6 <= obj.size <= MAX_SIZE + 1e-6, (obj.name, obj.size)
            assert np.allclose(m.center_mass, 0.0, atol=1e-6)
            assert obj.mass > 0 and 0.5 <= obj.friction <= 1.0
            assert obj.category == category and obj.convex_parts
            for part in obj.convex_parts:
                assert part.is_convex or np.isclose(part.volume, part.convex_hull.volume)
            thin.append(m.bounding_box_oriented.primitive.extents.min() <= 0.08)
    assert np.mean(thin) >= 0.8  # most objects fit a 10 cm hand across some dimension


def test_make_object_is_deterministic_and_validates():
    a = make_object(np.random.default_rng(5))
    b = make_object(np.random.default_rng(5))
    assert a.name == b.name and np.array_equal(a.mesh.vertices, b.mesh.vertices)
    with pytest.raises(ValueError):
        make_object(np.random.default_rng(0), "furniture")
    with pytest.raises(ValueError):
        make_object(np.random.default_rng(0), "toy", "rod")


def test_stable_poses_of_box_and_cylinder():
    rot, prob = stable_poses(trimesh.creation.box(extents=(0.1, 0.06, 0.02)))
    assert len(prob) == 6 and np.isclose(prob.sum(), 1.0)
    assert np.allclose(np.linalg.det(rot), 1.0)
    # the largest faces (0.1 x 0.06) subtend the most solid angle
    down = np.einsum("kij,j->ki", rot, [0.0, 0.0, 1.0])  # where each pose takes +z
    assert np.isclose(abs(down[0, 2]), 1.0) and np.isclose(abs(down[1, 2]), 1.0)
    # a long thin rod almost always lies on its side
    rot, prob = stable_poses(trimesh.creation.cylinder(radius=0.01, height=0.15, sections=32))
    side = np.abs(np.einsum("kij,j->ki", rot, [0.0, 0.0, 1.0])[:, 2]) < 1e-6
    assert prob[side].sum() > 0.9


def test_load_objects_from_obj_and_urdf(tmp_path):
    trimesh.creation.box(extents=(0.05, 0.04, 0.03)).export(tmp_path / "block.obj")
    (tmp_path / "meshes").mkdir()
    # a can in millimetres, scaled by the URDF: loaded once, through the URDF
    trimesh.creation.cylinder(radius=30.0, height=100.0).export(tmp_path / "meshes" / "can.stl")
    (tmp_path / "can.urdf").write_text(
        """<robot name="can"><link name="base">
             <inertial><mass value="0.33"/></inertial>
             <collision><origin xyz="0 0 0.05" rpy="0 0 0"/>
               <geometry><mesh filename="meshes/can.stl" scale="0.001 0.001 0.001"/></geometry>
             </collision></link></robot>"""
    )
    # an open surface (a box missing its top) still loads, with mass from its hull
    open_box = trimesh.creation.box(extents=(0.04, 0.04, 0.04))
    open_box.update_faces(open_box.face_normals[:, 2] < 0.5)
    open_box.export(tmp_path / "tray.ply")
    objs = {o.name: o for o in load_objects(tmp_path)}
    assert sorted(objs) == ["block", "can", "tray"]
    assert not objs["tray"].mesh.is_watertight
    assert objs["tray"].mass == pytest.approx(500.0 * 0.04**3)
    assert np.allclose(sorted(objs["can"].mesh.extents), [0.06, 0.06, 0.1], atol=1e-3)
    assert objs["can"].mass == pytest.approx(0.33)
    assert np.allclose(sorted(objs["block"].mesh.extents), [0.03, 0.04, 0.05])
    assert objs["block"].mass == pytest.approx(500.0 * 0.05 * 0.04 * 0.03)
    assert all(o.category == "loaded" for o in objs.values())
    assert objs["block"].mesh.is_watertight and objs["can"].mesh.is_watertight


def test_load_objects_reads_glb_and_off_and_names_repeated_stems_by_path(tmp_path):
    # a YCB-like tree: every object is */google_16k/textured.obj; one also as an STL
    for name, mesh in (
        ("002_can", trimesh.creation.cylinder(radius=0.03, height=0.1)),
        ("003_box", trimesh.creation.box((0.05, 0.06, 0.07))),
    ):
        (tmp_path / name / "google_16k").mkdir(parents=True)
        mesh.export(tmp_path / name / "google_16k" / "textured.obj")
    trimesh.creation.cylinder(radius=0.03, height=0.1).export(
        tmp_path / "002_can" / "google_16k" / "textured.stl"
    )
    trimesh.creation.box((0.04, 0.05, 0.06)).export(tmp_path / "crate.glb")
    trimesh.creation.icosphere(radius=0.03).export(tmp_path / "ball.off")
    objs = {o.name: o for o in load_objects(tmp_path)}
    assert sorted(objs) == [
        "002_can/google_16k/textured.obj",
        "002_can/google_16k/textured.stl",
        "003_box/google_16k/textured",
        "ball",
        "crate",
    ]
    assert np.allclose(sorted(objs["crate"].mesh.extents), [0.04, 0.05, 0.06])
    assert objs["ball"].mesh.extents == pytest.approx([0.06] * 3, rel=1e-3)
    assert np.allclose(sorted(objs["003_box/google_16k/textured"].mesh.extents), [0.05, 0.06, 0.07])


def test_load_objects_repairs_repeated_and_flipped_faces(tmp_path):
    """An exported box whose file repeats three faces, flips a copy of one and adds a
    zero-area face loads as the box: watertight, one convex part, its true volume's mass,
    centred on its centre."""
    box = trimesh.creation.box((0.05, 0.03, 0.07))
    faces = np.vstack([box.faces, box.faces[:3], box.faces[3:4, ::-1], [[0, 0, 1]]])
    trimesh.Trimesh(box.vertices, faces, process=False).export(tmp_path / "box.obj")
    (obj,) = load_objects(tmp_path, density=1000.0)
    assert obj.mesh.is_watertight and len(obj.convex_parts) == 1
    assert obj.mass == pytest.approx(1000.0 * 0.05 * 0.03 * 0.07, rel=1e-6)
    assert np.allclose(obj.mesh.bounds.mean(axis=0), 0.0, atol=1e-9)


def test_load_objects_reads_units_and_skips_what_cannot_be_an_object(tmp_path):
    trimesh.creation.box(extents=(60.0, 40.0, 30.0)).export(tmp_path / "box_mm.obj")
    trimesh.creation.box(extents=(15.0, 4.0, 3.0)).export(tmp_path / "bar_cm.obj")
    trimesh.creation.box(extents=(2.0, 1.0, 0.5)).export(tmp_path / "table.ply")  # 2 m
    trimesh.creation.box(extents=(0.1, 0.1, 0.0)).export(tmp_path / "sheet.obj")  # flat
    (tmp_path / "broken.stl").write_bytes(b"not a mesh")
    (tmp_path / "ghost.urdf").write_text(
        '<robot name="g"><link name="b"><collision><geometry>'
        '<mesh filename="missing.stl"/></geometry></collision></link></robot>'
    )
    # a convex decomposition (an L of two boxes) keeps its parts; one box is its own hull
    ell = trimesh.util.concatenate(
        [trimesh.creation.box((0.1, 0.02, 0.02)), trimesh.creation.box((0.02, 0.02, 0.08))]
    )
    ell.vertices[ell.faces[12:].ravel()] += (0.04, 0.0, 0.05)  # the second box: the upright
    ell.export(tmp_path / "ell.obj")
    skipped: list = []
    objs = {o.name: o for o in load_objects(tmp_path, skipped=skipped)}
    assert sorted(objs) == ["bar_cm", "box_mm", "ell", "table"]
    assert len(objs["ell"].convex_parts) == 2 and len(objs["box_mm"].convex_parts) == 1
    hull_volume = sum(p.volume for p in objs["ell"].convex_parts)
    assert hull_volume == pytest.approx(0.1 * 0.02 * 0.02 + 0.02 * 0.02 * 0.08, rel=1e-6)
    assert np.allclose(sorted(objs["box_mm"].mesh.extents), [0.03, 0.04, 0.06])  # millimetres
    assert np.allclose(sorted(objs["bar_cm"].mesh.extents), [0.03, 0.04, 0.15])  # centimetres
    assert objs["table"].mesh.extents.max() == pytest.approx(0.36)  # clamped into the range
    assert sorted(p.name for p, _ in skipped) == ["broken.stl", "ghost.urdf", "sheet.obj"]
    assert all(np.isfinite(o.mesh.center_mass).all() and o.mass > 0 for o in objs.values())


def test_a_non_convex_mesh_keeps_its_hole_and_its_parts_are_cached(tmp_path, monkeypatch):
    import trimesh.decomposition

    monkeypatch.setenv("MULTIGRASP_CACHE_DIR", str(tmp_path / "cache"))
    folder = tmp_path / "objects"
    folder.mkdir()
    ring = trimesh.creation.annulus(r_min=0.025, r_max=0.04, height=0.03, sections=48)
    ring.export(folder / "ring.obj")
    trimesh.creation.box((0.05, 0.04, 0.03)).export(folder / "block.obj")
    objs = {o.name: o for o in load_objects(folder)}
    parts = objs["ring"].convex_parts
    assert len(parts) > 2 and len(objs["block"].convex_parts) == 1
    # the hole stays open (a hull would fill it) and the parts hold the ring's volume
    centre = np.zeros((1, 3))  # the ring's centre of mass is its axis
    assert not any(p.contains(centre)[0] for p in parts)
    assert sum(p.volume for p in parts) == pytest.approx(ring.volume, rel=0.1)
    assert len(list((tmp_path / "cache" / "hulls").glob("*.npz"))) == 1

    def refuse(*args, **kwargs):
        raise AssertionError("decomposed again instead of reading the cache")

    monkeypatch.setattr(trimesh.decomposition, "convex_decomposition", refuse)
    again = {o.name: o for o in load_objects(folder)}["ring"].convex_parts
    assert all(np.array_equal(a.vertices, b.vertices) for a, b in zip(parts, again, strict=True))
    # an unusable cache costs only the recomputation
    monkeypatch.undo()
    monkeypatch.setenv("MULTIGRASP_CACHE_DIR", str(folder / "ring.obj"))  # a file, not a dir
    fresh = {o.name: o for o in load_objects(folder)}["ring"].convex_parts
    assert len(fresh) == len(parts)


# --- camera ----------------------------------------------------------------------------------


def test_ideal_depth_of_flat_table_and_back_projection():
    cam = DepthCamera(pose=look_at((0.0, 0.0, 0.6), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)))
    depth, ids = cam.render_depth([make_table()])
    assert depth.shape == (480, 640) and depth.dtype == np.float32
    assert np.allclose(depth, 0.6, atol=1e-5) and np.all(ids == 0)
    points, labels = depth_to_cloud(depth, cam.intrinsics, ids)
    world = points @ cam.pose[:3, :3].T + cam.pose[:3, 3]
    assert np.allclose(world[:, 2], 0.0, atol=1e-5) and np.all(labels == 0)
    assert np.abs(world[:, :2]).max() < 0.4  # D415 field of view at 0.6 m


def test_depth_noise_statistics_and_edge_dropout():
    cam = DepthCamera(pose=look_at((0.0, 0.0, 0.6), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)))
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    box.apply_translation((0.0, 0.0, 0.05))
    ideal, _ = cam.render_depth([make_table(), box])
    noisy, ids = cam.render_depth([make_table(), box], np.random.default_rng(0))
    flat = (ideal == np.float32(0.6)) & (noisy > 0)
    assert np.std(noisy[flat] - 0.6) == pytest.approx(cam.noise.sigma(0.6), rel=0.1)
    assert np.all(ids[noisy == 0] == -1)
    # about half the pixels at the box outline drop, few elsewhere
    edge = np.zeros_like(ideal, dtype=bool)
    edge[:, 1:] |= np.abs(np.diff(ideal, axis=1)) > 0.01
    assert 0.3 < np.mean(noisy[edge] == 0) < 0.8
    assert np.mean(noisy[flat | (noisy == 0)] == 0) < 0.05
    off = DepthCamera(pose=cam.pose, noise=DepthNoise(enabled=False))
    assert np.array_equal(
        off.render_depth([box], np.random.default_rng(0))[0], off.render_depth([box])[0]
    )


# --- scenes ----------------------------------------------------------------------------------


def test_scene_is_deterministic(scenes, clouds):
    again = make_scene(SEEDS[0])
    cloud = again.render()
    assert np.array_equal(cloud.points, clouds[SEEDS[0]].points)
    assert np.array_equal(cloud.labels, clouds[SEEDS[0]].labels)
    assert np.array_equal(again.camera.pose, scenes[SEEDS[0]].camera.pose)
    other = make_scene(SEEDS[0] + 100).render()
    assert other.points.shape != cloud.points.shape or not np.array_equal(
        other.points, cloud.points
    )


@pytest.mark.parametrize("seed", SEEDS)
def test_objects_rest_on_table_without_interpenetration(scenes, seed):
    scene = scenes[seed]
    meshes = scene.meshes_world()
    assert len(meshes) == 5
    manager = trimesh.collision.CollisionManager()
    for i, m in enumerate(meshes):
        assert abs(m.bounds[0, 2]) < 1e-3
        # statically stable: the centre of mass is over the contact patch
        contact = m.convex_hull.vertices[m.convex_hull.vertices[:, 2] < 1e-4][:, :2]
        com = m.center_mass[:2]
        eq = ConvexHull(contact).equations  # (F,3): inside where eq[:, :2] @ p + eq[:, 2] <= 0
        assert np.all(eq[:, :2] @ com + eq[:, 2] <= 1e-4), scene.objects[i].name
        manager.add_object(str(i), m)
    assert not manager.in_collision_internal()
    assert manager.min_distance_internal() > 0.002
    # objects stay in the placement area, well inside the table
    bounds = np.array([m.bounds for m in meshes])
    assert np.all(np.abs(bounds[:, :, 0]) < 0.45) and np.all(np.abs(bounds[:, :, 1]) < 0.35)


@pytest.mark.parametrize("seed", SEEDS)
def test_render_points_lie_on_their_surfaces(scenes, clouds, seed):
    scene, cloud = scenes[seed], clouds[seed]
    assert cloud.points.dtype == np.float32 and cloud.labels.dtype == np.int32
    pixels = scene.camera.width * scene.camera.height
    assert 0.85 * pixels < len(cloud.points) <= pixels  # full resolution minus dropouts
    assert np.all(cloud.points[:, 2] > 0)
    assert set(np.unique(cloud.labels)) <= {-1, *range(len(scene.objects))}
    meshes = scene.meshes_camera()
    for k, mesh in enumerate(meshes):
        pts = cloud.points[cloud.labels == k]
        if len(pts) == 0:
            continue
        d = _distances([mesh], pts)
        assert np.median(d) < 0.002 and np.quantile(d, 0.99) < 0.005, (k, scene.objects[k].name)
    plane = scene.table_plane_camera()
    assert np.isclose(np.linalg.norm(plane[:3]), 1.0) and plane[3] > 0
    assert 0.5 - 1e-6 <= plane[3] <= 0.7 / np.cos(np.deg2rad(15)) + 1e-6
    table = cloud.points[cloud.labels == -1]
    residual = np.abs(table @ plane[:3] + plane[3])
    assert np.median(residual) < 0.002 and np.quantile(residual, 0.99) < 0.005
    # the camera looks down (optical axis within 15 degrees of -z)
    assert cloud.camera_pose[2, 2] < -np.cos(np.deg2rad(15.0)) + 1e-9


def test_categories_filter_and_crowded_scene():
    scene = make_scene(3, num_objects=12, categories=["hardware", "toy"])
    assert len(scene.objects) == 12
    assert {o.category for o in scene.objects} <= {"hardware", "toy"}
    manager = trimesh.collision.CollisionManager()
    for i, m in enumerate(scene.meshes_world()):
        manager.add_object(str(i), m)
    assert not manager.in_collision_internal()
