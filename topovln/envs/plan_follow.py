"""``PlanFollowEnv``: follow a plan of topological-map nodes, with expert labels at every step.

Each episode is one task, drawn with ``PlanFollowConfig.task_probs``:

- ``ag`` / ``predefined``: a random path of at most ``max_nodes`` nodes in the house's
  agent-generated or designer map (a random start node; a random target ``min_hops..max_hops``
  hops away; the path is the graph's shortest path by edge length). The agent starts at the start
  node with a random heading (a multiple of 15 degrees).
- ``pointgoal``: a goal at most ``pointgoal_max`` metres (geodesic) from a random start; the plan
  is [start, goal] with panoramas rendered at both points.

The controller sees the plan's node panoramas ``("plan", "pano")`` (float32 [Kmax, H, W, 4],
RGB / 255 and depth / ``depth_scale``, zero beyond ``("plan", "length")``) and carries its state
``("plan", "k")`` (the subgoal index, 1 at reset) and ``("ctrl", ...)`` (`keys.CONTROLLER_STATE`:
phi_prev -1 and bumps 0 at reset), which the env declares in its observation and state specs and
copies from each step's input.

Privileged entries (never a policy input):

- ``("expert", "phi")``, ``("expert", "rho")``: the sector (global frame) of the expert waypoint
  ``lookahead`` metres along the expert path towards subgoal ``("expert", "subgoal")`` = the
  carried k, and the path distance to it (the distance to the subgoal once it is nearer than the
  lookahead). These label the triple (pano[k-1], observation, pano[k]) that the controller
  evaluates first in the next step, before any subgoal it consumes in that step, so the labels
  always match the panoramas they are stored with. ``phi`` is -1 when the plan is finished
  (k == length): such frames have no label.
- ``("expert", "action")``: the expert follower's action towards the first plan node from k on
  that the agent has not reached yet (been within ``reach_radius`` of); STOP at the final node.
- ``("expert", "k")``: privileged localisation, the first plan node (from 1) not reached yet
  (length once all are): what k would be if the controller localised perfectly.
- ``("task", ...)``: kind (index into ``TASKS``), scene (house seed), id (episode counter of this
  env), plan node positions and map node ids.
- ``("metrics", ...)``: running episode metrics (float32 scalars): success (the agent stopped
  within ``success_radius`` of the final node), steps, path_length, collisions, oscillations
  (a turn right after the opposite turn), reversals (a FORWARD more than 90 degrees away from the
  previous FORWARD: back-and-forth travel), premature_advances (a subgoal consumed while farther
  than ``premature_radius`` from it), nodes_reached, shortest_path (geodesic start to final node
  at reset) and distance_to_goal (geodesic, at reset and again when the episode ends). Read them
  at the ``done`` step of a rollout.

Episodes end on STOP (terminated) or after ``nav.max_steps`` actions (truncated).

Example:
    >>> cfg = PlanFollowConfig(maps_dir="cache/maps")
    >>> env = PlanFollowEnv(scene_seed=0, config=cfg, seed=0)  # builds the maps on first use
    >>> td = env.reset()
    >>> td["plan", "pano"].shape, td["expert", "phi"]
    (torch.Size([12, 64, 192, 4]), tensor(7))
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded

from topovln import keys
from topovln.envs.controller_state import (
    carry_controller_state,
    controller_state_spec,
    reset_controller_state,
)
from topovln.envs.motion import MotionStats
from topovln.envs.nav import NavEnv, NavEnvConfig
from topovln.envs.plan_expert import PlanExpert
from topovln.expert import ExpertConfig, ExpertPlanner
from topovln.expert.planner import SNAP_RADIUS
from topovln.maps import MapsConfig, MapStore
from topovln.sim import Action, AgentState, PanoramaConfig, SimConfig
from topovln.world import House, scene_id
from topovln.world.geometry import N_SECTORS, yaw_to_sector

TASKS = ("pointgoal", "ag", "predefined")

# Privileged keys of this env (topovln.keys): experts, metrics and evaluation only.
EXPERT_SUBGOAL = keys.EXPERT_SUBGOAL
EXPERT_K = keys.EXPERT_K
TASK_KIND = keys.TASK_KIND
TASK_SCENE = keys.TASK_SCENE
TASK_ID = keys.TASK_ID
TASK_PLAN_POSITIONS = keys.TASK_PLAN_POSITIONS
TASK_PLAN_NODES = keys.TASK_PLAN_NODES
METRICS = (
    "success",
    "steps",
    "path_length",
    "collisions",
    "oscillations",
    "reversals",
    "premature_advances",
    "nodes_reached",
    "shortest_path",
    "distance_to_goal",
)

_SAMPLE_TRIES = 50  # task draws before reset gives up on a house
_TARGET_TRIES = 8  # targets tried per start node (a weighted path may have too many nodes)


def metric_key(name: str) -> tuple[str, str]:
    """Tensordict key of episode metric ``name`` (one of ``METRICS``)."""
    if name not in METRICS:
        raise KeyError(f"unknown plan-following metric {name!r}; expected one of {METRICS}")
    return ("metrics", name)


@dataclass(frozen=True)
class PlanFollowConfig:
    """Configuration of :class:`PlanFollowEnv`."""

    nav: NavEnvConfig = field(default_factory=NavEnvConfig)
    """Simulator, step limit and navigation grid (the maps are rendered with ``nav.sim``)."""
    maps_dir: str = "cache/maps"
    """Map store folder (``topovln.maps.MapStore``); maps are built there on first use. One
    store serves the planner and the controller: node panoramas are stored at ``map_pano``'s
    size and resized on load to ``nav.sim.pano``'s."""
    map_pano: PanoramaConfig = field(default_factory=PanoramaConfig)
    """Renderer of the stored maps' node panoramas (part of the map cache key; the dataset's
    ``sim.pano``, so the planner's maps are the controller's)."""
    maps: MapsConfig = field(default_factory=MapsConfig)
    """How the maps are built (part of the map cache key)."""
    maps_seed: int = 0
    """Exploration seed of the maps."""
    task_probs: tuple[float, float, float] = (0.2, 0.4, 0.4)
    """Probabilities of the tasks ``TASKS`` = (pointgoal, ag, predefined); they sum to 1."""
    max_nodes: int = 12
    """Kmax: most nodes in a plan, and the node axis of ``("plan", "pano")``."""
    min_hops: int = 2
    """Fewest graph hops from the start node to the target of a map plan."""
    max_hops: int = 11
    """Most graph hops from the start node to the target of a map plan."""
    pointgoal_min: float = 1.5
    """Shortest geodesic distance (m) of a point goal (beyond the success radius)."""
    pointgoal_max: float = 5.0
    """Longest geodesic distance (m) of a point goal (paper: 5)."""
    success_radius: float = 1.0
    """Success: STOP within this geodesic distance (m) of the final node (paper: 1)."""
    reach_radius: float = 0.5
    """The expert counts a plan node as reached once within this path distance (m) of it."""
    premature_radius: float = 1.0
    """Diagnostics: consuming a subgoal farther than this (m) counts as a premature advance."""
    expert: ExpertConfig = field(default_factory=ExpertConfig)
    """Expert planner and follower; ``expert.lookahead`` is the waypoint distance (paper: 1 m)."""
    depth_scale: float = 15.0
    """Metres mapped to 1.0 in the plan panoramas' depth channel (ControllerConfig.depth_scale)."""
    labels: bool = True
    """Compute the expert labels and action (False, for evaluation, writes phi = -1, rho = 0 and
    STOP, and saves the expert's time)."""

    def __post_init__(self) -> None:
        probs = self.task_probs
        if len(probs) != len(TASKS) or any(p < 0 for p in probs) or abs(sum(probs) - 1) > 1e-6:
            raise ValueError(
                f"PlanFollowConfig.task_probs={list(probs)}: expected {len(TASKS)} probabilities "
                f">= 0 for {list(TASKS)} summing to 1"
            )
        if self.max_nodes < 2:
            raise ValueError(f"PlanFollowConfig.max_nodes={self.max_nodes}: must be >= 2")
        if not 1 <= self.min_hops <= self.max_hops:
            raise ValueError(
                f"PlanFollowConfig: min_hops={self.min_hops}, max_hops={self.max_hops}: "
                "expected 1 <= min_hops <= max_hops"
            )
        if not 0 < self.pointgoal_min <= self.pointgoal_max:
            raise ValueError(
                f"PlanFollowConfig: pointgoal_min={self.pointgoal_min}, pointgoal_max="
                f"{self.pointgoal_max}: expected 0 < pointgoal_min <= pointgoal_max (m)"
            )
        for name in ("success_radius", "reach_radius", "premature_radius", "depth_scale"):
            if not getattr(self, name) > 0:
                raise ValueError(f"PlanFollowConfig.{name}={getattr(self, name)!r}: must be > 0")
        if self.reach_radius < self.expert.stop_radius:
            raise ValueError(
                f"PlanFollowConfig.reach_radius={self.reach_radius} must be >= "
                f"expert.stop_radius={self.expert.stop_radius}, or the expert would stop at an "
                "intermediate node"
            )

    def map_store(self) -> MapStore:
        """The map store the env reads its maps from."""
        return MapStore(
            self.maps_dir,
            self.maps,
            SimConfig(pano=self.map_pano),
            self.nav.grid_cell,
            self.nav.agent_radius,
        )


def normalised_pano(rgb: np.ndarray, depth: np.ndarray, depth_scale: float) -> np.ndarray:
    """RGB / 255 and depth / ``depth_scale`` as float32 [..., H, W, 4] (as TopoMap.node_pano)."""
    return np.concatenate(
        [rgb.astype(np.float32) / 255.0, depth.astype(np.float32) / depth_scale], axis=-1
    )


@dataclass
class _Episode:
    """The current task and its running metrics."""

    kind: int
    positions: np.ndarray  # [L, 2] plan node positions
    nodes: np.ndarray  # [L] map node ids (-1 for point goals)
    pano: torch.Tensor  # [Kmax, H, W, 4]
    metrics: dict[str, float] = field(default_factory=lambda: dict.fromkeys(METRICS, 0.0))

    @property
    def length(self) -> int:
        return len(self.positions)


class PlanFollowEnv(NavEnv):
    """Plan following in one house (``scene_seed`` or ``house``) with expert labels."""

    def __init__(
        self,
        scene_seed: int | None = None,
        house: House | None = None,
        config: PlanFollowConfig | None = None,
        seed: int | None = None,
        device: str | torch.device = "cpu",
    ):
        self.task_config = config or PlanFollowConfig()
        super().__init__(scene_seed, house, self.task_config.nav, seed, device)
        cfg = self.task_config
        maps = cfg.map_store().get(self.house, scene_id(self.house.seed), cfg.maps_seed)
        missing = [
            kind
            for kind, p in zip(TASKS, cfg.task_probs, strict=True)
            if p > 0 and kind != "pointgoal" and kind not in maps
        ]
        if missing:
            raise ValueError(
                f"PlanFollowEnv: task_probs asks for {missing} plans but maps.kinds="
                f"{list(cfg.maps.kinds)}"
            )
        self.maps = maps
        self._graphs = {kind: topo.graph() for kind, topo in maps.items()}
        size = (cfg.nav.sim.pano.height, cfg.nav.sim.pano.width)
        self._node_pano = {
            kind: torch.from_numpy(topo.node_pano(cfg.depth_scale, size))
            for kind, topo in maps.items()
        }
        self.planner = ExpertPlanner(self.grid, cfg.expert)
        self.expert = PlanExpert(self.planner, cfg.reach_radius)
        self.motion = MotionStats()
        self.episode: _Episode | None = None
        self._episodes = 0
        self._k = 1
        self._ctrl = reset_controller_state()
        self._prev_xy = (0.0, 0.0)

    # --- specs ---------------------------------------------------------------------------------

    def _task_specs(self) -> dict[str, Any]:
        cfg = self.task_config
        pano = cfg.nav.sim.pano
        kmax = cfg.max_nodes

        def int1() -> Unbounded:
            return Unbounded(shape=(1,), dtype=torch.int64)

        def scalar(dtype: torch.dtype = torch.float32) -> Unbounded:
            return Unbounded(shape=(), dtype=dtype)

        return {
            "plan": Composite(
                pano=Unbounded(shape=(kmax, pano.height, pano.width, 4), dtype=torch.float32),
                length=int1(),
                k=int1(),
            ),
            "ctrl": controller_state_spec(),
            "expert": Composite(
                phi=scalar(torch.int64),
                rho=scalar(),
                action=scalar(torch.int64),
                subgoal=scalar(torch.int64),
                k=int1(),
            ),
            "task": Composite(
                kind=int1(),
                scene=int1(),
                id=int1(),
                plan_positions=Unbounded(shape=(kmax, 2), dtype=torch.float32),
                plan_nodes=Unbounded(shape=(kmax,), dtype=torch.int64),
            ),
            "metrics": Composite({name: scalar() for name in METRICS}),
        }

    def _make_specs(self) -> None:
        super()._make_specs()
        # The controller state is an input too: the policy writes it, the env carries it.
        self.state_spec = Composite(
            plan=Composite(k=Unbounded(shape=(1,), dtype=torch.int64)),
            ctrl=controller_state_spec(),
        )

    # --- tasks ---------------------------------------------------------------------------------

    def _task_reset(self, tensordict: TensorDictBase | None) -> AgentState:
        cfg = self.task_config
        kind = int(self._rng.choice(len(TASKS), p=np.asarray(cfg.task_probs)))
        for _ in range(_SAMPLE_TRIES):
            plan = self._sample_pointgoal() if kind == 0 else self._sample_node_path(TASKS[kind])
            if plan is not None:
                break
        else:
            raise RuntimeError(
                f"PlanFollowEnv: house {self.house.seed}: no {TASKS[kind]} task found in "
                f"{_SAMPLE_TRIES} draws (map too small for min_hops={cfg.min_hops}, or no point "
                f"{cfg.pointgoal_min}..{cfg.pointgoal_max} m from the start?)"
            )
        positions, nodes, pano = plan
        padded = torch.zeros(cfg.max_nodes, *pano.shape[1:], dtype=torch.float32)
        padded[: len(pano)] = pano
        self.episode = _Episode(kind, positions, nodes, padded)
        self.expert.reset(positions)
        self.motion.reset()
        self._episodes += 1
        self._k, self._ctrl = 1, reset_controller_state()
        start = self.grid.snap(positions[0])
        self._prev_xy = (float(start[0]), float(start[1]))
        distance = self.grid.geodesic_distance(start, positions[-1])
        self.episode.metrics["shortest_path"] = distance
        self.episode.metrics["distance_to_goal"] = distance
        return AgentState.from_steps(start[0], start[1], int(self._rng.integers(N_SECTORS)))

    def _sample_pointgoal(self) -> tuple[np.ndarray, np.ndarray, torch.Tensor] | None:
        cfg = self.task_config
        start = self.grid.sample_navigable(self._rng, 1)[0]
        # Raw 8-connected distances overestimate the geodesic, so goals stay within the bound.
        dist = self.grid.distance_field(start)
        cells = np.argwhere((dist >= cfg.pointgoal_min) & (dist <= cfg.pointgoal_max))
        if len(cells) == 0:
            return None
        goal = self.grid.to_world(cells[self._rng.integers(len(cells))])
        panos = [self.sim.render(p) for p in (start, goal)]
        pano = normalised_pano(
            np.stack([p.rgb for p in panos]), np.stack([p.depth for p in panos]), cfg.depth_scale
        )
        return np.stack([start, goal]), np.array([-1, -1]), torch.from_numpy(pano)

    def _sample_node_path(self, kind: str) -> tuple[np.ndarray, np.ndarray, torch.Tensor] | None:
        cfg = self.task_config
        graph, topo = self._graphs[kind], self.maps[kind]
        start = int(self._rng.integers(topo.num_nodes))
        hops = nx.single_source_shortest_path_length(graph, start, cutoff=cfg.max_hops)
        targets = sorted(n for n, h in hops.items() if h >= cfg.min_hops)
        for target in self._rng.permutation(targets)[:_TARGET_TRIES]:
            path = nx.shortest_path(graph, start, int(target), weight="length")
            if len(path) <= cfg.max_nodes and self._connected(topo.positions[path]):
                nodes = np.asarray(path, dtype=np.int64)
                return topo.positions[nodes], nodes, self._node_pano[kind][nodes]
        return None

    def _connected(self, positions: np.ndarray) -> bool:
        """Every node lies (within the expert's snap radius) in one navigable component."""
        snapped = np.stack([self.grid.snap(p) for p in positions])
        if np.any(np.linalg.norm(snapped - positions, axis=1) > SNAP_RADIUS):
            return False
        i, j = self.grid.to_cell(snapped).T
        return len(set(self.grid.component_labels[i, j].tolist())) == 1

    # --- stepping ------------------------------------------------------------------------------

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        ep = self.episode
        k = tensordict.get(keys.PLAN_K, None)
        if k is not None:
            k = int(k.reshape(-1)[0])
            if not 1 <= k <= ep.length:
                raise ValueError(
                    f"PlanFollowEnv step: {keys.PLAN_K}={k} must be in 1..{ep.length} "
                    "(the plan's length)"
                )
            self._count_premature(k)
            self._k = k
        carry_controller_state(tensordict, self._ctrl)
        self._prev_xy = (self.state.x, self.state.y)
        return super()._step(tensordict)

    def _count_premature(self, k: int) -> None:
        ep, pos = self.episode, self.state.position
        for node in range(self._k, min(k, ep.length)):
            if self._path_distance(pos, ep.positions[node]) > self.task_config.premature_radius:
                ep.metrics["premature_advances"] += 1

    def _path_distance(self, a: np.ndarray, b: np.ndarray) -> float:
        return self.expert.path_distance(a, b)

    def _task_step(self, action: Action, collided: bool) -> tuple[float, bool]:
        ep, cfg = self.episode, self.task_config
        m = ep.metrics
        self.motion.update(action, self._prev_xy, self.state.position, self.state.heading, collided)
        m.update(self.motion.values)
        stop = action == Action.STOP
        if stop or self._steps >= cfg.nav.max_steps:
            m["distance_to_goal"] = self.grid.geodesic_distance(
                self.state.position, ep.positions[-1]
            )
        m["success"] = float(stop and m["distance_to_goal"] <= cfg.success_radius)
        return m["success"], stop

    def _task_observation(self) -> dict[str, Any]:
        ep, cfg = self.episode, self.task_config
        self._mark_reached()
        phi, rho, action = self._labels() if cfg.labels else (-1, 0.0, Action.STOP)
        kmax = cfg.max_nodes
        positions = torch.zeros(kmax, 2, dtype=torch.float32)
        positions[: ep.length] = torch.from_numpy(ep.positions)
        nodes = torch.full((kmax,), -1, dtype=torch.int64)
        nodes[: ep.length] = torch.from_numpy(ep.nodes)

        def int1(v: int) -> torch.Tensor:
            return torch.tensor([v], dtype=torch.int64)

        return {
            "plan": {"pano": ep.pano, "length": int1(ep.length), "k": int1(self._k)},
            "ctrl": dict(self._ctrl),
            "expert": {
                "phi": torch.tensor(phi, dtype=torch.int64),
                "rho": torch.tensor(rho, dtype=torch.float32),
                "action": torch.tensor(int(action), dtype=torch.int64),
                "subgoal": torch.tensor(self._k, dtype=torch.int64),
                "k": int1(self._expert_k()),
            },
            "task": {
                "kind": int1(ep.kind),
                "scene": int1(self.house.seed),
                "id": int1(self._episodes - 1),
                "plan_positions": positions,
                "plan_nodes": nodes,
            },
            "metrics": {k: torch.tensor(v, dtype=torch.float32) for k, v in ep.metrics.items()},
        }

    def _mark_reached(self) -> None:
        self.episode.metrics["nodes_reached"] = float(self.expert.mark_reached(self.state.position))

    def _expert_k(self) -> int:
        return self.expert.first_unreached()

    def _labels(self) -> tuple[int, float, Action]:
        """(phi*, rho*) towards subgoal k (phi* = -1 when the plan is finished) and the expert
        action towards the first node from k on not reached yet (the final node last)."""
        ep, pos = self.episode, self.state.position
        action = self.expert.action(pos, self.state.heading, self._k)
        if self._k >= ep.length:
            return -1, 0.0, action
        subgoal = ep.positions[self._k]
        waypoint, rho = self.planner.waypoint(pos, subgoal)
        towards = waypoint - pos if rho > 1e-6 else subgoal - pos
        if np.linalg.norm(towards) > 1e-6:
            phi = yaw_to_sector(math.atan2(towards[1], towards[0]))
        else:  # on the subgoal itself: any direction is right, keep the heading
            phi = yaw_to_sector(self.state.heading)
        return int(phi), float(rho), action
