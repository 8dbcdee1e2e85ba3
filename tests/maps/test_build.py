"""Maps of a real generated house, panoramas rendered by SAPIEN (tiny panoramas)."""

from dataclasses import replace

import networkx as nx
import numpy as np
import pytest

from topovln.expert import ExpertFollower, ExpertPlanner
from topovln.maps import MapsConfig, MapStore
from topovln.maps.reachability import line_of_sight
from topovln.maps.stats import map_stats
from topovln.sim import PanoramaConfig, SimConfig
from topovln.world import NavGrid, generate_house, scene_id

SIM = SimConfig(pano=PanoramaConfig(height=16, width=48))
SEED = 5


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return MapStore(tmp_path_factory.mktemp("maps"), MapsConfig(), SIM)


@pytest.fixture(scope="module")
def maps(store):
    return store.get(generate_house(SEED), scene_id(SEED), seed=0)


@pytest.fixture(scope="module")
def grid():
    return NavGrid.from_house(generate_house(SEED))


def test_maps_meet_the_quality_bar(maps, grid):
    follower = ExpertFollower(ExpertPlanner(grid))
    for kind, topo in maps.items():
        s = map_stats(topo, grid, follower)
        assert s["components"] == 1, kind
        assert s["coverage"] >= 0.9, (kind, s)
        assert s["edge_traversal"] >= 0.95, (kind, s)
        assert s["nodes_off_navigable"] == 0, kind
        assert s["edge_category_mismatches"] == 0, kind


def test_nodes_carry_panoramas_rooms_and_sighted_edges(maps, grid):
    house = generate_house(SEED)
    for topo in maps.values():
        assert topo.rgb.shape == (topo.num_nodes, 16, 48, 3) and topo.rgb.dtype == np.uint8
        assert topo.depth.shape == (topo.num_nodes, 16, 48, 1)
        assert (topo.depth > 0).all()
        for i, p in enumerate(topo.positions):
            room = house.room_at(*p)
            assert topo.rooms[i] == (room.id if room else -1)
        a, b = topo.positions[topo.edges[:, 0]], topo.positions[topo.edges[:, 1]]
        assert line_of_sight(grid, a, b).all()
        assert (np.linalg.norm(a - b, axis=1) < 4.0).all()
        assert nx.is_connected(topo.graph())


def test_store_loads_and_rebuilds_only_on_change(store, maps):
    house = generate_house(SEED)
    built = store.built
    again = store.get(house, scene_id(SEED), seed=0)
    assert store.built == built
    np.testing.assert_array_equal(again["ag"].positions, maps["ag"].positions)
    np.testing.assert_array_equal(again["ag"].rgb, maps["ag"].rgb)
    other = MapStore(store.root, replace(store.config, kinds=("predefined",)), SIM)
    other.get(house, scene_id(SEED), seed=0)
    assert other.built == 1  # a different config is a different input


def test_same_seed_same_map(tmp_path, maps):
    fresh = MapStore(tmp_path, MapsConfig(kinds=("ag",)), SIM)
    topo = fresh.get(generate_house(SEED), scene_id(SEED), seed=0)["ag"]
    np.testing.assert_array_equal(topo.positions, maps["ag"].positions)
    np.testing.assert_array_equal(topo.edges, maps["ag"].edges)
