"""Reference paths as node paths on small hand-made maps."""

import networkx as nx
import numpy as np
import pytest

from topovln.data.nodepaths import NodePathMatcher, erase_loops
from topovln.maps import TopoMap
from topovln.world import NavGrid

CELL = 0.05


def open_grid(wall: tuple[float, float, float] | None = None) -> NavGrid:
    """Free space over x in [-4, 10), y in [-4, 4); ``wall`` (x, y0, y1) blocks a segment."""
    xs, ys = np.arange(-4, 10, CELL), np.arange(-4, 4, CELL)
    free = np.ones((len(ys), len(xs)), bool)
    if wall is not None:
        x, y0, y1 = wall
        free[(ys >= y0)[:, None] & (ys <= y1)[:, None] & (np.abs(xs - x) < CELL)[None]] = False
    return NavGrid(free, (-4.0, -4.0), CELL)


def topo(positions, edges) -> TopoMap:
    g = nx.Graph()
    for i, p in enumerate(positions):
        g.add_node(i, pos=tuple(p))
    g.add_edges_from(edges)
    n = len(positions)
    return TopoMap.from_graph(
        "ag",
        "test",
        g,
        np.full(n, -1),
        np.zeros((n, 2, 24, 3), np.uint8),
        np.zeros((n, 2, 24, 1), np.float32),
    )


def matcher(t: TopoMap, grid: NavGrid | None = None) -> NodePathMatcher:
    return NodePathMatcher(t.positions, t.graph(), grid or open_grid())


# A corridor of nodes 2 m apart along x, and a side node 4 (above node 1) linked to 0 and 2 only.
CORRIDOR = [(0, 0), (2, 0), (4, 0), (6, 0), (2, 1.2)]
CORRIDOR_EDGES = [(0, 1), (1, 2), (2, 3), (0, 4), (4, 2)]


def test_straight_path_visits_each_node_in_order():
    nodes, reason = matcher(topo(CORRIDOR, CORRIDOR_EDGES)).match(
        np.array([[0.1, 0.1], [5.9, -0.1]]), max_snap=2.0, step=0.1
    )
    assert reason is None and nodes == (0, 1, 2, 3)


def test_jump_between_non_adjacent_nodes_is_bridged_by_the_graph():
    # Without edge 1-2 the closest-node sequence 0,1,2,3 must go 1 -> 0 -> 4 -> 2, and the loop
    # through 0 is erased, leaving 0, 4, 2, 3: a path along edges.
    t = topo(CORRIDOR, [e for e in CORRIDOR_EDGES if e != (1, 2)])
    nodes, reason = matcher(t).match(np.array([[0.0, 0.0], [6.0, 0.0]]), 2.0, 0.1)
    assert reason is None and nodes == (0, 4, 2, 3)
    g = t.graph()
    assert all(g.has_edge(a, b) for a, b in zip(nodes[:-1], nodes[1:], strict=True))


def test_oscillation_between_two_nodes_is_erased():
    # The path wiggles across the bisector of nodes 1 and 4 before going on.
    path = np.array([[0, 0], [2, 0.5], [2, 0.7], [2, 0.5], [2, 0.7], [4, 0], [6, 0]], float)
    nodes, reason = matcher(topo(CORRIDOR, CORRIDOR_EDGES)).match(path, 2.0, 0.05)
    assert reason is None and len(set(nodes)) == len(nodes)
    assert nodes[0] == 0 and nodes[-1] == 3


@pytest.mark.parametrize(
    "path, reason",
    [
        ([[0.0, 2.5], [6.0, 0.0]], "start_far"),  # start 2.5 m from node 0, the closest
        ([[0.0, 0.0], [6.0, 2.1]], "goal_far"),
    ],
)
def test_far_start_or_goal_discards(path, reason):
    assert matcher(topo(CORRIDOR, CORRIDOR_EDGES)).match(np.array(path), 2.0, 0.1) == (None, reason)


def test_within_two_metres_is_kept():
    nodes, reason = matcher(topo(CORRIDOR, CORRIDOR_EDGES)).match(
        np.array([[-1.9, 0.0], [6.0, 0.0]]), 2.0, 0.1
    )
    assert reason is None and nodes[0] == 0


def test_a_node_behind_a_wall_is_not_the_closest():
    # The goal (6.6, 0) is 0.6 m from node 3 (6, 0) straight, through a wall at x = 6.3 that
    # leaves a way round only above y = 3: node 5 at (8, 0), 1.4 m away, is the closer one on foot.
    t = topo([*CORRIDOR, (8, 0)], [*CORRIDOR_EDGES, (3, 5)])
    grid = open_grid(wall=(6.3, -4.0, 3.0))
    around = np.array([[0.0, 0.0], [6.0, 0.0], [6.0, 3.5], [6.6, 3.5], [6.6, 0.0]])
    nodes, reason = matcher(t, grid).match(around, 8.0, 0.1)
    assert reason is None and nodes[-1] == 5
    assert matcher(t).match(around, 8.0, 0.1)[0][-1] == 3  # Euclidean-like without the wall


def test_disconnected_map_discards():
    t = topo(CORRIDOR, [(0, 1), (2, 3), (0, 4)])
    assert matcher(t).match(np.array([[0.0, 0.0], [6.0, 0.0]]), 2.0, 0.1) == (None, "disconnected")


def test_erase_loops():
    assert erase_loops([1, 2, 3, 2, 4]) == [1, 2, 4]
    assert erase_loops([1, 2, 1, 2, 3]) == [1, 2, 3]
    assert erase_loops([5, 6, 7, 8, 5]) == [5]
    assert erase_loops([]) == []
