"""Building topological graphs: agent-generated (AG) maps from exploration trajectories and
"designer" (predefined, R2R-like) graphs from the house plan.

AG maps follow appendix A.2: each dense trajectory is sparsified greedily with the reachability
estimator, the sparsified graphs are merged by adding every edge with RE > p_sparse, and nodes
with RE > p_merge are merged (the neighbours of both become the merged node's neighbours, except
those whose reachability drops to p_sparse or below). Graphs are small (tens to a few hundred
nodes), so networkx holds them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np
from skimage.graph import MCP_Geometric

from topovln.maps.reachability import (
    ReachabilityConfig,
    pairwise_reachability,
    reachability,
)
from topovln.world.house import House
from topovln.world.navgrid import NavGrid


def sparsify_trajectory(
    grid: NavGrid, positions: np.ndarray, config: ReachabilityConfig
) -> list[int]:
    """Indices of the trajectory points kept as nodes (the greedy rule of appendix A.2).

    From node ``i`` the next node is the largest ``j`` such that RE(p_i, p_k) > p_sparse for
    every ``i < k <= j``; the last point is always kept.
    """
    positions = np.asarray(positions, dtype=np.float64)
    keep = [0]
    i, n = 0, len(positions)
    while i < n - 1:
        j = _last_reachable(grid, positions, i, config)
        keep.append(j)
        i = j
    return keep


def _last_reachable(
    grid: NavGrid, positions: np.ndarray, i: int, config: ReachabilityConfig, chunk: int = 64
) -> int:
    """Largest j > i with RE(p_i, p_k) > p_sparse for all i < k <= j (at least i + 1)."""
    n = len(positions)
    for start in range(i + 1, n, chunk):
        ks = np.arange(start, min(start + chunk, n))
        re = reachability(
            grid, np.broadcast_to(positions[i], (len(ks), 2)), positions[ks], config.d_sp
        )
        bad = np.flatnonzero(re <= config.p_sparse)
        if len(bad):
            return max(int(ks[bad[0]]) - 1, i + 1)
    return n - 1


def connect_by_reachability(grid: NavGrid, graph: nx.Graph, config: ReachabilityConfig) -> nx.Graph:
    """Add an edge between every pair of nodes with RE > p_sparse."""
    nodes = list(graph.nodes)
    pos = np.array([graph.nodes[n]["pos"] for n in nodes])
    re = pairwise_reachability(grid, pos, config.d_sp)
    for a, b in zip(*np.nonzero(np.triu(re > config.p_sparse, k=1)), strict=True):
        graph.add_edge(nodes[a], nodes[b])
    return graph


def merge_close_nodes(grid: NavGrid, graph: nx.Graph, config: ReachabilityConfig) -> nx.Graph:
    """Merge node pairs with RE > p_merge, most reachable pair first, until none is left.

    The surviving node keeps its own position (so its recorded panorama stays true) and inherits
    the other's neighbours whose reachability from it stays above p_sparse. A merge that would
    split the map in two (the only link across a doorway) is skipped. Since survivors never move,
    the reachability matrix is computed once.
    """
    graph = graph.copy()
    nodes = list(graph.nodes)
    pos = np.array([graph.nodes[n]["pos"] for n in nodes]).reshape(-1, 2)
    re = pairwise_reachability(grid, pos, config.d_sp)
    index = {n: i for i, n in enumerate(nodes)}
    candidate = np.triu(re, k=1)
    candidate[candidate <= config.p_merge] = 0.0
    while candidate.any():
        a, b = np.unravel_index(np.argmax(candidate), candidate.shape)
        keep, drop = nodes[a], nodes[b]
        # Keep the better connected node: more of the map is in sight from it.
        if graph.degree(drop) > graph.degree(keep):
            keep, drop = drop, keep
        k = index[keep]
        lost = [
            nb
            for nb in graph.neighbors(drop)
            if nb != keep and not graph.has_edge(keep, nb) and re[k, index[nb]] <= config.p_sparse
        ]
        candidate[a, b] = 0.0
        if lost and _cuts_map(graph, keep, drop, lost):
            continue  # this merge would split the map: keep both nodes
        for nb in list(graph.neighbors(drop)):
            if nb != keep and re[k, index[nb]] > config.p_sparse:
                graph.add_edge(keep, nb)
        graph.remove_node(drop)
        d = index[drop]
        candidate[d, :] = 0.0
        candidate[:, d] = 0.0
    return graph


def _cuts_map(graph: nx.Graph, keep, drop, lost: list) -> bool:
    """Whether removing ``drop`` (its kept edges moved to ``keep``) disconnects ``lost``."""
    trial = graph.copy()
    for nb in graph.neighbors(drop):
        if nb != keep and nb not in lost:
            trial.add_edge(keep, nb)
    trial.remove_node(drop)
    reach = nx.node_connected_component(trial, keep)
    return any(nb not in reach for nb in lost)


def repair_connectivity(grid: NavGrid, graph: nx.Graph, config: ReachabilityConfig) -> nx.Graph:
    """Join disconnected components by inserting nodes along the shortest grid path between them.

    Merging can cut the only edge across a doorway; a map that cannot be planned across is
    useless, so the gap is bridged with nodes at most d_sp / 2 apart (each pair in line of sight).
    """
    graph = graph.copy()
    next_id = max(graph.nodes, default=-1) + 1
    while nx.number_connected_components(graph) > 1:
        comps = sorted(nx.connected_components(graph), key=len, reverse=True)
        main, other = comps[0], comps[1]
        pa = np.array([graph.nodes[n]["pos"] for n in main])
        pb = np.array([graph.nodes[n]["pos"] for n in other])
        d = np.linalg.norm(pa[:, None] - pb[None], axis=-1)
        ia, ib = np.unravel_index(np.argmin(d), d.shape)
        na, nb = list(main)[ia], list(other)[ib]
        path = grid.shortest_path(pa[ia], pb[ib])
        chain = [na]
        for p in _bridge_points(grid, path, config.d_sp / 2)[1:-1]:
            graph.add_node(next_id, pos=(float(p[0]), float(p[1])), source="bridge")
            chain.append(next_id)
            next_id += 1
        chain.append(nb)
        nx.add_path(graph, chain)
        connect_by_reachability(grid, graph, config)
    return graph


def _bridge_points(grid: NavGrid, path: np.ndarray, spacing: float) -> np.ndarray:
    """The path's corners (each in sight of the next), long straight runs split every
    ``spacing`` metres."""
    out = [path[0]]
    for p, q in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(q - p) / spacing)))
        out.extend(p + (q - p) * k / n for k in range(1, n + 1))
    return np.array(out)


def fill_coverage_gaps(
    grid: NavGrid, graph: nx.Graph, visited: np.ndarray, radius: float, config: ReachabilityConfig
) -> nx.Graph:
    """Add visited places that lie more than ``radius`` m (geodesic) from every node as nodes.

    Greedy merging can leave explored corners and alcoves far from any node; the agent has been
    there (and seen them), so the farthest such place becomes a node, connected by reachability,
    until every visited place is within ``radius`` of a node.
    """
    graph = graph.copy()
    next_id = max(graph.nodes, default=-1) + 1
    cells = grid.to_cell(visited)
    costs = np.where(grid.free, 1.0, np.inf)
    while True:
        starts = [
            tuple(int(v) for v in grid.to_cell(grid.snap(graph.nodes[n]["pos"])))
            for n in graph.nodes
        ]
        dist, _ = MCP_Geometric(costs, fully_connected=True).find_costs(starts)
        d = dist[cells[:, 0], cells[:, 1]] * grid.cell
        d[~np.isfinite(d)] = -1.0  # points off the main component cannot be covered
        far = int(np.argmax(d))
        if d[far] <= radius:
            return graph
        pos = visited[far]
        graph.add_node(next_id, pos=(float(pos[0]), float(pos[1])), source="coverage")
        others = [n for n in graph.nodes if n != next_id]
        other_pos = np.array([graph.nodes[n]["pos"] for n in others])
        re = reachability(grid, np.broadcast_to(pos, other_pos.shape), other_pos, config.d_sp)
        graph.add_edges_from((next_id, others[i]) for i in np.flatnonzero(re > config.p_sparse))
        next_id += 1


def agent_generated_graph(
    grid: NavGrid,
    trajectories: Sequence[np.ndarray],
    config: ReachabilityConfig,
    coverage_radius: float | None = None,
) -> nx.Graph:
    """The AG map from exploration trajectories ([T, 2] positions each).

    With ``coverage_radius`` set, :func:`fill_coverage_gaps` runs after merging (an addition to
    the paper's procedure; ``None`` gives the paper's maps exactly).
    """
    graph = nx.Graph()
    for t, traj in enumerate(trajectories):
        kept = sparsify_trajectory(grid, traj, config)
        ids = []
        for k in kept:
            node = graph.number_of_nodes()
            graph.add_node(node, pos=tuple(float(v) for v in traj[k]), source=f"traj{t}:{k}")
            ids.append(node)
        nx.add_path(graph, ids)
    connect_by_reachability(grid, graph, config)
    graph = merge_close_nodes(grid, graph, config)
    if coverage_radius is not None:
        graph = fill_coverage_gaps(
            grid, graph, np.concatenate(trajectories), coverage_radius, config
        )
    return repair_connectivity(grid, graph, config)


@dataclass(frozen=True)
class PredefinedConfig:
    """Where a designer would put nodes (the R2R-like graph)."""

    door_offset: float = 0.6
    """Distance (m) from a door's centre to the node on each side of it."""
    grid_spacing: float = 2.5
    """Rooms get a lattice of nodes at the centres of cells at most this wide (m)."""
    min_separation: float = 0.9
    """Candidate nodes closer than this to an already placed node are dropped."""

    def __post_init__(self) -> None:
        for name in ("door_offset", "grid_spacing", "min_separation"):
            if getattr(self, name) <= 0:
                raise ValueError(f"PredefinedConfig.{name}={getattr(self, name)!r}: must be > 0")


def predefined_graph(
    house: House, grid: NavGrid, config: PredefinedConfig, reach: ReachabilityConfig
) -> nx.Graph:
    """Designer nodes: both sides of every door, room centres, a grid in large rooms."""
    candidates: list[tuple[np.ndarray, str]] = []
    for door in house.doors:
        normal = np.array([0.0, 1.0]) if door.axis == "x" else np.array([1.0, 0.0])
        for side in (-1, 1):
            p = np.array([door.x, door.y]) + side * config.door_offset * normal
            candidates.append((p, f"door{door.id}"))
    for room in house.rooms:
        # Cell centres of the coarsest grid whose cells are at most grid_spacing wide: one node
        # in a small room, a lattice in a large one.
        nx_ = max(1, int(np.ceil((room.x1 - room.x0) / config.grid_spacing)))
        ny_ = max(1, int(np.ceil((room.y1 - room.y0) / config.grid_spacing)))
        for gx in room.x0 + (np.arange(nx_) + 0.5) * (room.x1 - room.x0) / nx_:
            for gy in room.y0 + (np.arange(ny_) + 0.5) * (room.y1 - room.y0) / ny_:
                candidates.append((np.array([gx, gy]), f"room{room.id}"))
    graph = nx.Graph()
    placed: list[np.ndarray] = []
    for p, source in candidates:
        if not grid.is_navigable(p):
            p = grid.snap(p)
            # A snapped point that left its room (through a wall) would mislabel the node.
            if house.room_at(*p) is None:
                continue
        if placed and np.min(np.linalg.norm(np.array(placed) - p, axis=1)) < config.min_separation:
            continue
        graph.add_node(len(placed), pos=(float(p[0]), float(p[1])), source=source)
        placed.append(p)
    connect_by_reachability(grid, graph, reach)
    return repair_connectivity(grid, graph, reach)
