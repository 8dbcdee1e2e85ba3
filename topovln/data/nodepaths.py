"""An episode's reference path as a path of nodes in a topological map (paper: "we compared the
ground truth trajectory positions with the closest nodes in the topological maps").

The reference path is resampled every ``step`` metres and each point replaced by its closest
node by geodesic distance on the house's ``NavGrid`` (a Euclidean-closest node can stand behind
a wall, metres of walking away: a path ending there would stop out of the goal's reach); repeats
of a node in a row are merged; where two consecutive nodes are not joined by an edge, the map's
shortest path between them (by edge length) is inserted; loops are then erased (a node met again
cuts the nodes since its first visit), so the result is a simple path along edges of the map.
An episode whose start or goal is farther than ``max_snap`` geodesic metres from its closest
node is discarded for that map (paper: 2 m), as is one whose nodes the map does not connect.

Example:
    >>> matcher = NodePathMatcher(topo.positions, topo.graph(), grid)    # doctest: +SKIP
    >>> nodes, reason = matcher.match(reference_path, max_snap=2.0, step=0.1)  # doctest: +SKIP
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from topovln.data.sampling import resample_path
from topovln.world import NavGrid

# Why an episode has no node path in a map.
DISCARD_REASONS = ("start_far", "goal_far", "disconnected")


def erase_loops(nodes: list[int]) -> list[int]:
    """``nodes`` with every loop cut out: when a node comes again, the nodes after its first
    visit are dropped. Consecutive nodes of the result were consecutive in ``nodes``."""
    out: list[int] = []
    index: dict[int, int] = {}
    for n in nodes:
        if n in index:
            for m in out[index[n] + 1 :]:
                del index[m]
            del out[index[n] + 1 :]
        else:
            index[n] = len(out)
            out.append(n)
    return out


class NodePathMatcher:
    """Matches paths to the nodes of one map (``positions`` [N, 2] and its undirected graph) in
    the house of ``grid``."""

    def __init__(self, positions: np.ndarray, graph: nx.Graph, grid: NavGrid):
        self.positions = np.asarray(positions, dtype=np.float64)
        self.graph = graph
        self.grid = grid
        if not len(self.positions):
            raise ValueError("NodePathMatcher: the map has no nodes")
        self._fields: np.ndarray | None = None  # [N, H, W] geodesic metres to each node

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index of the geodesically closest node to each point (M, 2), and its distance
        (inf where no node is reachable)."""
        if self._fields is None:
            self._fields = self.grid.distance_fields(self.positions)
        d = self.grid.field_values(self._fields, points)  # [N, M]
        idx = np.argmin(d, axis=0)
        return idx, d[idx, np.arange(d.shape[1])]

    def match(
        self, path: np.ndarray, max_snap: float, step: float
    ) -> tuple[tuple[int, ...] | None, str | None]:
        """(node path, None), or (None, reason) with reason in ``DISCARD_REASONS``."""
        points = resample_path(path, step)
        nodes, dist = self.closest(points)
        if dist[0] > max_snap:
            return None, "start_far"
        if dist[-1] > max_snap:
            return None, "goal_far"
        seq = [int(nodes[0])]
        for n in map(int, nodes[1:]):
            if n == seq[-1]:
                continue
            if self.graph.has_edge(seq[-1], n):
                seq.append(n)
                continue
            try:
                bridge = nx.shortest_path(self.graph, seq[-1], n, weight="length")
            except nx.NetworkXNoPath:
                return None, "disconnected"
            seq.extend(bridge[1:])
        return tuple(erase_loops(seq)), None
