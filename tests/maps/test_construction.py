import math

import networkx as nx
import numpy as np
import pytest

from topovln.maps.construction import (
    agent_generated_graph,
    merge_close_nodes,
    sparsify_trajectory,
)
from topovln.maps.reachability import (
    ReachabilityConfig,
    category_parts,
    edge_category,
    line_of_sight,
    reachability,
)
from topovln.world.navgrid import NavGrid


class OpenGrid(NavGrid):
    """A 12 m x 6 m empty room with a wall at x = 6 (a 1 m door at y in [0, 1])."""

    def __init__(self):
        cell = 0.05
        ny, nx = 120, 240
        free = np.ones((ny, nx), dtype=bool)
        free[[0, -1], :] = False
        free[:, [0, -1]] = False
        wall_col = int(round(6.0 / cell))
        free[20:, wall_col - 2 : wall_col + 3] = False  # door for y < 1 m
        super().__init__(free=free, origin=(0.0, 0.0), cell=cell)


@pytest.fixture(scope="module")
def grid():
    return OpenGrid()


def test_reachability_formula(grid):
    cfg = ReachabilityConfig()
    a, b = np.array([1.0, 3.0]), np.array([3.0, 3.0])
    assert reachability(grid, a, b, cfg.d_sp) == pytest.approx((4.0 - 2.0) / 4.0)
    assert reachability(grid, a, np.array([5.5, 3.0]), cfg.d_sp) == 0.0  # too far
    # Through the wall at x = 6: no line of sight, though only 1 m apart.
    assert not line_of_sight(grid, np.array([5.5, 3.0]), np.array([6.5, 3.0]))
    assert reachability(grid, np.array([5.5, 3.0]), np.array([6.5, 3.0]), cfg.d_sp) == 0.0
    assert line_of_sight(grid, np.array([5.5, 0.5]), np.array([6.5, 0.5]))


def test_edge_categories_match_polar_geometry():
    src = np.zeros((6, 2))
    dst = np.array([[1, 0], [0, 3], [-6, 0], [0, -1.5], [2.5, 2.5], [3, -3.1]], dtype=float)
    cats = edge_category(src, dst)
    direction, dist_bin = category_parts(cats)
    for d, (k, r) in zip(dst, zip(direction, dist_bin, strict=True), strict=True):
        yaw = math.degrees(math.atan2(d[1], d[0])) % 360
        assert min(abs(yaw - 45 * k), 360 - abs(yaw - 45 * k)) <= 22.5
        length = np.linalg.norm(d)
        assert r == (0 if length < 2 else 1 if length < 5 else 2)
    assert list(cats) == [0, 7, 14, 18, 4, 22]


def test_edge_categories_in_an_agents_frame_turn_with_its_heading():
    src, dst = np.zeros((2, 2)), np.array([[0.0, 1.0], [-3.0, 0.0]])  # north 1 m, west 3 m
    assert edge_category(src, dst).tolist() == [6, 13]  # world: north is bin 2, west bin 4
    facing_north = edge_category(src, dst, math.pi / 2)
    assert category_parts(facing_north)[0].tolist() == [0, 2]  # ahead, and west on its left
    facing_west = edge_category(src, dst, math.radians(180))
    assert category_parts(facing_west)[0].tolist() == [6, 0]  # north on its right, west ahead
    assert category_parts(facing_west)[1].tolist() == category_parts(facing_north)[1].tolist()


def test_sparsify_straight_corridor(grid):
    traj = np.stack([np.arange(0.5, 5.6, 0.25), np.full(21, 3.0)], axis=1)
    kept = sparsify_trajectory(grid, traj, ReachabilityConfig())
    assert kept[0] == 0 and kept[-1] == len(traj) - 1
    gaps = np.diff(traj[kept, 0])
    assert np.all(gaps < 4.0) and gaps[0] == pytest.approx(3.75)


def test_merge_close_nodes(grid):
    g = nx.Graph()
    pts = [(1.0, 3.0), (1.5, 3.0), (4.0, 3.0), (4.2, 3.1)]
    for i, p in enumerate(pts):
        g.add_node(i, pos=p)
    g.add_edges_from([(0, 1), (1, 2), (2, 3)])
    merged = merge_close_nodes(grid, g, ReachabilityConfig())
    assert merged.number_of_nodes() == 2
    assert nx.is_connected(merged)


def test_ag_graph_crosses_the_door(grid):
    # Two trajectories, one per side of the wall, joined by a third through the door.
    left = np.stack([np.linspace(1, 5, 17), np.full(17, 4.0)], 1)
    right = np.stack([np.linspace(7, 11, 17), np.full(17, 4.0)], 1)
    through = np.stack([np.linspace(4, 8, 17), np.full(17, 0.5)], 1)
    g = agent_generated_graph(grid, [left, right, through], ReachabilityConfig())
    assert nx.is_connected(g)
    pos = np.array([g.nodes[n]["pos"] for n in g.nodes])
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    assert d.min() >= 2.0 - 1e-9  # p_merge = 0.5 with d_sp = 4 m merges nodes within 2 m


def test_disconnected_pieces_are_bridged(grid):
    left = np.stack([np.linspace(1, 3, 9), np.full(9, 4.0)], 1)
    right = np.stack([np.linspace(9, 11, 9), np.full(9, 4.0)], 1)
    g = agent_generated_graph(grid, [left, right], ReachabilityConfig())
    assert nx.is_connected(g)
    for a, b in g.edges:
        assert line_of_sight(grid, np.array(g.nodes[a]["pos"]), np.array(g.nodes[b]["pos"]))
