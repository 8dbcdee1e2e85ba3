"""Mesh scenes: a house exported to .glb and loaded back matches the house; meshes of other
formats, axes and floors load; bad meshes fail with one line."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from topovln.bench.scene import scene_round_trip
from topovln.cli import main
from topovln.sim.export import export_house
from topovln.world import MeshSceneConfig, generate_house, is_mesh_scene, load_mesh_scene
from topovln.world.mesh_grid import find_floors


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "house-0003.glb"
    export_house(generate_house(3), path)
    return path


def test_round_trip_matches_the_house(exported):
    """The issue's round trip: grid IoU >= 0.95, geodesics within 2 %, panoramas close. (Before
    the door trim was marked as no obstacle, 77% of house 3's pairs were within 2 %.)"""
    report = scene_round_trip(3, pairs=40, views=2, out=exported)
    assert report["grid_iou"] >= 0.95
    assert report["geodesic_pairs"] >= 30 and report["geodesic_unreachable"] == 0
    assert report["geodesic_rel_error"]["mean"] <= 0.02
    assert report["geodesic_rel_error"]["within_2pct"] >= 0.95
    assert report["psnr_db"]["min"] >= 35.0  # colours round to 8 bits in the .glb
    assert report["depth_abs_error_m"] < 0.01


def test_export_keeps_semantics_and_is_y_up(exported):
    scene = load_mesh_scene(exported)
    assert scene.floors[0][0] == pytest.approx(0.0, abs=0.01) and len(scene.floors) == 1
    assert {p.semantic for p in scene.parts} >= {1, 2, 3, 4}  # floor, wall, ceiling, door
    assert scene.bounds[0] < 0 < scene.bounds[2]  # x kept; y-up -> z-up maps file -z to y
    raw = trimesh.load(str(exported), force="scene").dump()
    heights = np.concatenate([m.vertices[:, 1] for m in raw])
    assert heights.min() == pytest.approx(-0.02, abs=1e-3)  # the floor slab, y up in the file
    assert is_mesh_scene("mp3d/abc/abc.glb") and not is_mesh_scene("house-0003")


def _room(z0: float, colour: tuple[int, int, int, int]) -> trimesh.Trimesh:
    """A 4 x 3 m closed room (floor slab, walls, ceiling) with a 1 x 1 m block, its floor at z0."""
    parts = [
        trimesh.creation.box(bounds=[[0, 0, z0 - 0.05], [4, 3, z0]]),  # floor slab
        trimesh.creation.box(bounds=[[0, 0, z0 + 2.5], [4, 3, z0 + 2.55]]),  # ceiling
        trimesh.creation.box(bounds=[[-0.1, 0, z0], [0, 3, z0 + 2.5]]),
        trimesh.creation.box(bounds=[[4, 0, z0], [4.1, 3, z0 + 2.5]]),
        trimesh.creation.box(bounds=[[-0.1, -0.1, z0], [4.1, 0, z0 + 2.5]]),
        trimesh.creation.box(bounds=[[-0.1, 3, z0], [4.1, 3.1, z0 + 2.5]]),
        trimesh.creation.box(bounds=[[1.5, 1.0, z0], [2.5, 2.0, z0 + 0.8]]),  # a block
    ]
    mesh = trimesh.util.concatenate(parts)
    mesh.visual.vertex_colors = np.tile(np.array(colour, np.uint8), (len(mesh.vertices), 1))
    return mesh


def test_parts_marked_as_no_obstacle_render_but_do_not_block(tmp_path, exported):
    doors = [p for p in load_mesh_scene(exported).parts if p.semantic == 4]
    assert doors and not any(p.obstacle for p in doors)  # the house's trim, through extras
    room, post = (
        _room(0.0, (200, 200, 200, 255)),
        trimesh.creation.box(bounds=[[1, 2.2, 0], [1.2, 2.4, 2]]),
    )
    for obstacle, blocked in ((True, True), (False, False)):
        post.metadata["obstacle"] = obstacle
        scene = trimesh.Scene()
        scene.add_geometry(room, geom_name="room")
        scene.add_geometry(post, geom_name="post")
        path = tmp_path / f"post_{obstacle}.glb"
        scene.export(path)
        loaded = load_mesh_scene(path, MeshSceneConfig(up_axis="z"))
        assert len(loaded.parts) == 2  # rendered either way
        assert (not loaded.navgrid().is_navigable(np.array([[1.1, 2.3]]))[0]) == blocked
    post.metadata["obstacle"] = "no"
    scene = trimesh.Scene([room, post])
    scene.export(tmp_path / "bad.glb")
    with pytest.raises(ValueError, match="obstacle='no'; expected true or false"):
        load_mesh_scene(tmp_path / "bad.glb", MeshSceneConfig(up_axis="z"))


def test_vertex_coloured_z_up_ply_with_two_floors(tmp_path):
    path = tmp_path / "two_floors.ply"
    trimesh.util.concatenate(
        [_room(0.0, (200, 40, 40, 255)), _room(3.0, (40, 200, 40, 255))]
    ).export(path)
    config = MeshSceneConfig(up_axis="z", floor_height=3.0)
    scene = load_mesh_scene(path, config)
    assert scene.floor_z == pytest.approx(3.0, abs=0.02)
    assert sorted(round(h, 1) for h, _ in find_floors(scene.triangles)) == [-3.0, 0.0]
    grid = scene.navgrid(0.05, 0.18)
    # Inside the walls less the radius, less the block grown by the radius (cell centres are
    # inflated from the boundary cells' centres, half a cell inside the solid: 0.155 m).
    expected = (4 - 0.31) * (3 - 0.31) - (1 + 0.31) ** 2
    assert grid.navigable_area == pytest.approx(expected, rel=0.03)
    assert grid.is_navigable(np.array([0.5, 0.5])) and not grid.is_navigable(np.array([2.0, 1.5]))
    assert not grid.is_navigable(np.array([5.0, 1.5]))  # outside
    part = scene.parts[0]
    assert part.texture is not None and part.texture.dtype == np.uint8  # a colour palette
    assert tuple(part.texture[0, 0, :3]) in {(200, 40, 40), (40, 200, 40)}
    lower = load_mesh_scene(path, MeshSceneConfig(up_axis="z"))  # default: the largest floor
    assert lower.floor_z in (pytest.approx(0.0, abs=0.02), pytest.approx(3.0, abs=0.02))


def test_bad_meshes_fail_with_one_line(tmp_path, exported):
    with pytest.raises(FileNotFoundError, match="no such mesh file"):
        load_mesh_scene(tmp_path / "missing.glb")
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"not a mesh")
    with pytest.raises(ValueError, match=r"bad.glb: not a readable \.glb mesh"):
        load_mesh_scene(bad)
    with pytest.raises(ValueError, match="unsupported scene format '.fbx'"):
        load_mesh_scene(tmp_path / "scene.fbx")
    with pytest.raises(ValueError, match=r"no floor at height 3.00 m \(floors at 0.00 m"):
        load_mesh_scene(exported, MeshSceneConfig(floor_height=3.0))
    with pytest.raises(ValueError, match="up_axis"):
        MeshSceneConfig(up_axis="x")
    for argv in (
        ["scene", "info", "--scene", str(tmp_path / "missing.glb")],
        ["scene", "info", "--scene", str(bad)],
    ):
        assert main(argv) == 2


def test_start_off_the_floor_is_refused(exported):
    from tensordict import TensorDict

    from topovln.envs import NavEnv

    env = NavEnv(house=load_mesh_scene(exported))  # the mesh's grid and SAPIEN scene
    assert env.grid.is_navigable(env.grid.sample_navigable(np.random.default_rng(0), 1)[0])
    off = TensorDict({"state": {"position": torch.tensor([-5.0, -5.0])}}, [])
    with pytest.raises(ValueError, match=r"not navigable in house-0003.glb"):
        env.reset(off)


def test_a_floor_without_ceiling_is_still_a_floor():
    """A mesh with no downward faces at all (an open floor plate): every upward face counts."""
    plate = trimesh.creation.box(bounds=[[0, 0, -0.1], [3, 2, 0]])
    up = plate.triangles[plate.face_normals[:, 2] > 0.5]
    ((height, area),) = find_floors(up)
    assert height == pytest.approx(0.0) and area == pytest.approx(6.0, rel=0.05)
