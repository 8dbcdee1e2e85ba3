"""Map quality statistics: size, degree, coverage, expert traversability, connectivity."""

from __future__ import annotations

import networkx as nx
import numpy as np
from skimage.graph import MCP_Geometric

from topovln.expert import ExpertFollower
from topovln.maps.reachability import edge_category
from topovln.maps.topomap import TopoMap
from topovln.sim.kinematics import Action, AgentState, step_agent
from topovln.world.geometry import yaw_to_sector
from topovln.world.navgrid import NavGrid


def coverage(topo: TopoMap, grid: NavGrid, radius: float = 2.0) -> float:
    """Share of the navigable area (main component) within ``radius`` m geodesic of a node."""
    labels = grid.component_labels
    main = labels == np.bincount(labels[labels > 0]).argmax()
    costs = np.where(grid.free, 1.0, np.inf)
    starts = [tuple(int(v) for v in grid.to_cell(grid.snap(p))) for p in topo.positions]
    dist, _ = MCP_Geometric(costs, fully_connected=True).find_costs(starts)
    return float(((dist * grid.cell <= radius) & main).sum() / main.sum())


def traverse_edge(
    grid: NavGrid,
    follower: ExpertFollower,
    a: np.ndarray,
    b: np.ndarray,
    tolerance: float = 0.5,
    max_steps: int = 200,
) -> bool:
    """Whether the expert follower, starting at ``a`` facing ``b``, stops within ``tolerance``
    metres of ``b`` using the agent's real kinematics."""
    d = b - a
    state = AgentState.from_steps(a[0], a[1], yaw_to_sector(np.arctan2(d[1], d[0])))
    for _ in range(max_steps):
        action = follower.act(state.position, state.heading, b)
        if action == Action.STOP:
            break
        state, _ = step_agent(state, action, grid)
    return bool(np.linalg.norm(state.position - b) <= tolerance)


def map_stats(topo: TopoMap, grid: NavGrid, follower: ExpertFollower) -> dict:
    """nodes, edges (undirected), mean_degree, coverage, edge_traversal, components, and sanity
    counts (nodes off navigable space, edge categories that disagree with geometry)."""
    g = topo.graph()
    pairs = {tuple(sorted(map(int, e))) for e in topo.edges}
    ok = [traverse_edge(grid, follower, topo.positions[a], topo.positions[b]) for a, b in pairs]
    expected = edge_category(topo.positions[topo.edges[:, 0]], topo.positions[topo.edges[:, 1]])
    return {
        "nodes": topo.num_nodes,
        "edges": len(pairs),
        "mean_degree": float(np.mean([d for _, d in g.degree])) if topo.num_nodes else 0.0,
        "coverage": coverage(topo, grid),
        "edge_traversal": float(np.mean(ok)) if ok else 0.0,
        "components": nx.number_connected_components(g),
        "nodes_off_navigable": int(sum(not grid.is_navigable(p) for p in topo.positions)),
        "edge_category_mismatches": int((expected != topo.edge_cat).sum()),
    }
