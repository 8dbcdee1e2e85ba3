"""Build a house's topological maps: explore, construct the AG and designer graphs, render every
node's panorama.

Example:
    >>> maps = build_maps(house, simulator, MapsConfig(), seed=0)
    >>> maps["ag"].num_nodes, maps["predefined"].num_nodes
"""

from __future__ import annotations

import hashlib
import json
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field

import numpy as np

from topovln.expert import ExpertConfig, ExpertFollower, ExpertPlanner
from topovln.maps.construction import PredefinedConfig, agent_generated_graph, predefined_graph
from topovln.maps.exploration import ExplorationConfig, Trajectory, explore
from topovln.maps.reachability import ReachabilityConfig
from topovln.maps.topomap import MAP_KINDS, TopoMap
from topovln.world.house import House
from topovln.world.mesh_scene import MeshScene
from topovln.world.navgrid import NavGrid

FORMAT_SALT = "topovln-maps-v1"


@dataclass(frozen=True)
class MapsConfig:
    """Everything that decides a house's maps (its hash names the cache entry)."""

    kinds: tuple[str, ...] = MAP_KINDS
    """Which maps to build: "ag" (agent-generated) and/or "predefined" (designer graph)."""
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    reachability: ReachabilityConfig = field(default_factory=ReachabilityConfig)
    predefined: PredefinedConfig = field(default_factory=PredefinedConfig)
    expert: ExpertConfig = field(default_factory=ExpertConfig)
    coverage_radius: float | None = 2.0
    """AG maps: add explored places farther than this (m, geodesic) from every node as nodes;
    null builds the paper's maps exactly (sparsify, merge trajectories, merge nodes)."""

    def __post_init__(self) -> None:
        bad = [k for k in self.kinds if k not in MAP_KINDS]
        if bad or not self.kinds:
            raise ValueError(
                f"MapsConfig.kinds={list(self.kinds)!r}: expected a non-empty subset "
                f"of {list(MAP_KINDS)}"
            )
        if self.coverage_radius is not None and self.coverage_radius <= 0:
            raise ValueError(
                f"MapsConfig.coverage_radius={self.coverage_radius!r}: must be > 0 or null"
            )


def maps_key(
    house: House | MeshScene, config: MapsConfig, render_signature: dict, seed: int
) -> str:
    """Digest of every input of a house's maps: the house, the config, the renderer, the seed."""
    blob = json.dumps(
        {
            "salt": FORMAT_SALT,
            "house": house.to_json(),
            "config": asdict(config),
            "render": render_signature,
            "seed": seed,
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class _Timer:
    """Accumulates wall time per phase into ``timings`` (seconds), when one is given."""

    def __init__(self, timings: dict[str, float] | None):
        self.timings = timings

    @contextmanager
    def __call__(self, phase: str):
        start = time.perf_counter()
        yield
        if self.timings is not None:
            self.timings[phase] = self.timings.get(phase, 0.0) + time.perf_counter() - start


def build_maps(
    house: House | MeshScene,
    simulator,
    grid: NavGrid,
    config: MapsConfig,
    seed: int,
    scene_id: str,
    timings: dict[str, float] | None = None,
) -> tuple[dict[str, TopoMap], list[Trajectory]]:
    """The requested maps of ``house`` and the exploration trajectories behind the AG map.

    ``simulator`` renders the node panoramas (anything with ``render(xy)`` returning an object
    with ``rgb`` and ``depth``). ``timings``, if given, receives seconds per phase.
    """
    if "predefined" in config.kinds and not house.rooms:
        raise ValueError(
            f"{scene_id}: the scene has no room labels, which the predefined (designer) map "
            "places its nodes by; build its AG map only (maps kinds [ag])"
        )
    timed = _Timer(timings)
    rng = np.random.default_rng([seed, house.seed])
    planner = ExpertPlanner(grid, config.expert)
    trajectories: list[Trajectory] = []
    graphs = {}
    if "ag" in config.kinds:
        with timed("exploration"):
            trajectories = explore(grid, ExpertFollower(planner), rng, config.exploration)
        with timed("ag_graph"):
            graphs["ag"] = agent_generated_graph(
                grid,
                [t.positions for t in trajectories],
                config.reachability,
                config.coverage_radius,
            )
    if "predefined" in config.kinds:
        with timed("predefined_graph"):
            graphs["predefined"] = predefined_graph(
                house, grid, config.predefined, config.reachability
            )
    maps = {}
    for kind, graph in graphs.items():
        order = sorted(graph.nodes)
        pos = np.array([graph.nodes[n]["pos"] for n in order])
        with timed("render_nodes"):
            panos = [simulator.render(p) for p in pos]
        rooms = [room.id if (room := house.room_at(*p)) is not None else -1 for p in pos]
        maps[kind] = TopoMap.from_graph(
            kind,
            scene_id,
            graph,
            np.array(rooms),
            np.stack([p.rgb for p in panos]),
            np.stack([p.depth for p in panos]),
            trajectories=[t.positions for t in trajectories] if kind == "ag" else [],
            meta={
                "seed": seed,
                "house_seed": house.seed,
                "sources": [graph.nodes[n].get("source", "") for n in order],
            },
        )
    return maps, trajectories
