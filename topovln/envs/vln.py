"""``VLNEnv``: instruction following over the episode files of one split and one map kind.

Each reset loads the next episode: its house (scenes switch between episodes), the start pose
from the file, the instruction tokens, the house's topological map of the env's kind and the
start node (the first node of the episode's node path: the node nearest the start, as the
planner data uses). VLN-CE's rules: an episode ends at STOP (terminated) or after
``nav.max_steps`` = 500 actions (truncated); a blocked FORWARD slides along the wall
(``nav.sim.sliding``, as the controller is trained).

Observations (topovln.keys): the panorama ``("obs", ...)``; the map ``("map", ...)`` padded to
``Nmax`` nodes / ``Emax`` edges (node features from the feature cache) and its id
``("map", "id")``; ``("instr", ...)``; ``("plan", "start")``. The node panoramas are not
observations: a policy gathers those of its plan from a ``NodePanoramaBank`` of the same map
store by ``("map", "id")`` (``DatasetMaps.panorama_bank``), instead of the env copying every
node's panorama at every step.

The plan state ``("plan", "nodes" | "length" | "k")`` and the controller's ``("ctrl", ...)``
(`keys.CONTROLLER_STATE`) are the policy's: the env declares them in its state spec, starts them
empty (length 0: not planned yet; k 1; the controller's reset values) and copies them from each
step's input, so a planner that runs once per episode and a controller that advances along the
plan both find their state in the next step.

Privileged (metrics and oracles only, never a policy input): ``("state", ...)``,
``("task", ...)`` (scene, goal, the episode's ground-truth node path ``gt_nodes``, its index in
the split) and ``("metrics", ...)`` (motion statistics, and the geodesic ``distance_to_goal``
at reset and when the episode ends).

With ``labels`` on, ``("expert", "action")`` is the shortest-path follower's action towards the
episode's goal (``ExpertFollower``; STOP within the expert's stop radius): the end-to-end agents'
DAgger expert, as VLN-CE's. The action ``ACTION_EXPERT`` (-1) executes the plan expert's
action (``PlanExpert``: towards the first plan node not reached yet, STOP at the last) instead
of a policy's: the ``expert`` controller diagnostic.

Episodes: ``sampling="eval"`` deals the split's episodes round-robin to ``workers`` envs
(worker ``w`` runs episodes ``w, w + workers, ...`` in file order and then starts over), so a
``ParallelEnv`` of any width runs each episode exactly once in its first
``episodes_of_worker(n, w, workers)`` episodes; ``"train"`` samples episodes at random.

Example:
    >>> env = VLNEnv(VLNEnvConfig(split="val_unseen", map_kind="ag"), dataset_config)
    >>> td = env.reset()
    >>> td["map", "node_feat"].shape, td["plan", "length"]   # doctest: +SKIP
    (torch.Size([97, 128]), tensor([0]))
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded

from topovln import keys
from topovln.data.config import DatasetConfig
from topovln.data.episode import Episode
from topovln.data.source import DatasetMaps
from topovln.envs.controller_state import (
    carry_controller_state,
    controller_state_spec,
    reset_controller_state,
)
from topovln.envs.motion import MOTION_METRICS, MotionStats
from topovln.envs.nav import NavEnv, NavEnvConfig
from topovln.envs.plan_expert import PlanExpert
from topovln.expert import ExpertConfig, ExpertPlanner
from topovln.maps import EDGE_FRAMES, MAP_KINDS, TopoMap, node_feature_path
from topovln.sim import Action, AgentState, PanoramaConfig, SimConfig

ACTION_EXPERT = -1  # "take the plan expert's action" (the expert controller diagnostic)
VLN_METRICS = (*MOTION_METRICS, "distance_to_goal")
SAMPLINGS = ("eval", "train")


def _default_nav() -> NavEnvConfig:
    pano = PanoramaConfig.preset("cpu", height=32, width=96)
    return NavEnvConfig(sim=SimConfig(pano=pano, sliding=True), max_steps=500)


def episodes_of_worker(n: int, worker: int, workers: int) -> int:
    """How many of ``n`` episodes worker ``worker`` of ``workers`` runs in eval sampling."""
    return len(range(worker, n, workers))


@dataclass(frozen=True)
class VLNEnvConfig:
    """Configuration of :class:`VLNEnv`."""

    nav: NavEnvConfig = field(default_factory=_default_nav)
    """Simulator (observation panoramas at the controller's size), step limit (VLN-CE: 500)
    and sliding (on, as the controller is trained)."""
    dataset: str = "data/topovln-cpu"
    """Dataset folder (episode files, houses, card)."""
    maps_cache: str = "cache/maps"
    """The map store the dataset's node paths index (one store for planner and controller)."""
    split: str = "val_unseen"
    """Split whose episodes run."""
    map_kind: str = "ag"
    """Topological map kind: "ag" (agent-generated) or "predefined"."""
    sampling: Literal["eval", "train"] = "eval"
    """"eval": each worker's share of the split in file order; "train": random episodes."""
    episode_ids: tuple[int, ...] = ()
    """Only these episodes of the split (empty: all)."""
    max_plan_nodes: int = 21
    """Kmax, the plan axis: most nodes of a plan (the planner's max_steps + 1)."""
    max_map_nodes: int = 0
    """Nmax, the node axis of the map keys; 0 takes the largest map of the split's houses."""
    max_map_edges: int = 0
    """Emax, the edge axis of the map keys; 0 takes the most edges of the split's maps."""
    max_instr_len: int = 128
    """L, the token axis; longer instructions keep their first L tokens."""
    feature_digest: str | None = None
    """Digest of the node feature extractor whose cached features fill ``("map", "node_feat")``
    (a planner checkpoint's ``feature_digest``); None writes zeros of width 1 (oracle planners
    need none)."""
    feature_dir: str = "cache/node_feat"
    """Folder of the cached node features (``topovln.maps.node_feature_path``)."""
    edge_frame: str = "world"
    """Frame of ``("map", "edge_cat")``'s directions (``topovln.maps.EDGE_FRAMES``): "world",
    the map's, or "start", the episode's start heading (a planner's ``edge_frame``)."""
    expert: ExpertConfig = field(default_factory=ExpertConfig)
    """The plan expert's planner (for ``ACTION_EXPERT``)."""
    reach_radius: float = 0.5
    """The plan expert counts a node as reached within this path distance (m)."""
    labels: bool = False
    """Publish ``("expert", "action")``: the shortest-path follower's action towards the goal
    (privileged: the DAgger expert of the end-to-end agents)."""

    def __post_init__(self) -> None:
        if self.map_kind not in MAP_KINDS:
            raise ValueError(
                f"VLNEnvConfig.map_kind={self.map_kind!r}: expected one of {MAP_KINDS}"
            )
        if self.edge_frame not in EDGE_FRAMES:
            raise ValueError(
                f"VLNEnvConfig.edge_frame={self.edge_frame!r}: expected one of {EDGE_FRAMES}"
            )
        if self.sampling not in SAMPLINGS:
            raise ValueError(
                f"VLNEnvConfig.sampling={self.sampling!r}: expected one of {list(SAMPLINGS)}"
            )
        if self.max_plan_nodes < 2 or self.max_instr_len < 1:
            raise ValueError(
                f"VLNEnvConfig: max_plan_nodes={self.max_plan_nodes} must be >= 2 and "
                f"max_instr_len={self.max_instr_len} >= 1"
            )
        if self.max_map_nodes < 0 or self.max_map_edges < 0:
            raise ValueError(
                f"VLNEnvConfig: max_map_nodes={self.max_map_nodes} and max_map_edges="
                f"{self.max_map_edges} must be >= 0"
            )


@dataclass
class _MapTensors:
    """One house's map, padded to the env's axes."""

    topo: TopoMap
    map_id: torch.Tensor
    node_feat: torch.Tensor
    node_mask: torch.Tensor
    edge_index: torch.Tensor
    edge_cat: torch.Tensor
    edge_mask: torch.Tensor


class VLNEnv(NavEnv):
    """The episodes of ``config.split`` in ``config.map_kind`` maps; ``dataset`` is the dataset's
    build config (its card's "config" block). ``worker`` / ``workers`` set the eval share."""

    def __init__(
        self,
        config: VLNEnvConfig,
        dataset: DatasetConfig,
        worker: int = 0,
        workers: int = 1,
        seed: int | None = None,
        device: str | torch.device = "cpu",
    ):
        if not 0 <= worker < workers:
            raise ValueError(f"VLNEnv: worker={worker} must be in 0..workers-1 (workers={workers})")
        self.vln_config = cfg = config
        self.source = DatasetMaps(cfg.dataset, dataset, cfg.maps_cache)
        self.episodes, self.skipped = self._select_episodes()
        self.share = self.episodes[worker::workers] if cfg.sampling == "eval" else self.episodes
        if not self.share:
            raise ValueError(
                f"VLNEnv: worker {worker} of {workers} gets none of the {len(self.episodes)} "
                f"episodes of {cfg.split}: use at most {len(self.episodes)} workers"
            )
        self._positions = {ep.episode_id: i for i, ep in enumerate(self.episodes)}
        self._maps = self._load_maps()
        super().__init__(
            house=self.source.house(self.share[0].scene_id),
            config=cfg.nav,
            seed=seed,
            device=device,
        )
        self._experts: dict[str, PlanExpert] = {}
        self.motion = MotionStats()
        self.episode: Episode | None = None
        self._cursor = 0
        self._episodes_started = 0
        self._index = 0
        self._distance = 0.0
        self._plan = self._empty_plan()
        self._ctrl = reset_controller_state()
        self._expert_plan: tuple[int, ...] | None = None
        self._prev_xy = (0.0, 0.0)

    # --- episodes and maps ---------------------------------------------------------------------

    def _select_episodes(self) -> tuple[list[Episode], dict[str, int]]:
        cfg = self.vln_config
        episodes = self.source.episodes(cfg.split)
        if cfg.episode_ids:
            known = {ep.episode_id for ep in episodes}
            missing = sorted(set(cfg.episode_ids) - known)
            if missing:
                raise ValueError(
                    f"VLNEnv: episode ids {missing} are not in split {cfg.split!r} of "
                    f"{cfg.dataset} ({len(episodes)} episodes)"
                )
            wanted = set(cfg.episode_ids)
            episodes = [ep for ep in episodes if ep.episode_id in wanted]
        kept, skipped = [], {"no_node_path": 0, "plan_too_long": 0}
        for ep in episodes:
            path = ep.node_path(cfg.map_kind)
            if path is None:  # start or goal too far from every node of this map kind
                skipped["no_node_path"] += 1
            elif len(path) > cfg.max_plan_nodes:
                skipped["plan_too_long"] += 1
            else:
                kept.append(ep)
        if not kept:
            which = f"episodes {list(cfg.episode_ids)}" if cfg.episode_ids else "episode"
            raise ValueError(
                f"VLNEnv: no {which} of {cfg.split!r} in {cfg.dataset} has a node path in "
                f"{cfg.map_kind!r} maps of at most {cfg.max_plan_nodes} nodes ({skipped})"
            )
        return kept, skipped

    def _load_maps(self) -> dict[str, _MapTensors]:
        cfg = self.vln_config
        scenes = sorted({ep.scene_id for ep in self.episodes})
        topos = {s: self.source.maps(s)[cfg.map_kind] for s in scenes}
        n_max = max(t.num_nodes for t in topos.values())
        e_max = max(len(t.edges) for t in topos.values())
        for name, want, have in (
            ("nodes", cfg.max_map_nodes, n_max),
            ("edges", cfg.max_map_edges, e_max),
        ):
            if want and want < have:
                raise ValueError(
                    f"VLNEnvConfig.max_map_{name}={want}: the {cfg.map_kind} maps of "
                    f"{cfg.split} have up to {have} {name}"
                )
        self.n_max, self.e_max = cfg.max_map_nodes or n_max, cfg.max_map_edges or e_max
        out = {}
        for scene, topo in topos.items():
            feat = self._node_features(scene, topo)
            n, e = topo.num_nodes, len(topo.edges)
            node_feat = torch.zeros(self.n_max, feat.shape[1])
            node_feat[:n] = feat
            edge_index = torch.zeros(self.e_max, 2, dtype=torch.int64)
            edge_index[:e] = torch.as_tensor(topo.edges, dtype=torch.int64)
            edge_cat = torch.zeros(self.e_max, dtype=torch.int64)
            edge_cat[:e] = torch.as_tensor(topo.edge_cat, dtype=torch.int64)
            out[scene] = _MapTensors(
                topo,
                torch.tensor([self.source.map_id(scene)], dtype=torch.int64),
                node_feat,
                torch.arange(self.n_max) < n,
                edge_index,
                edge_cat,
                torch.arange(self.e_max) < e,
            )
        dims = {m.node_feat.shape[1] for m in out.values()}
        if len(dims) != 1:
            raise ValueError(f"VLNEnv: node features of different widths {sorted(dims)}")
        self.feat_dim = dims.pop()
        return out

    def _node_features(self, scene: str, topo: TopoMap) -> torch.Tensor:
        cfg = self.vln_config
        if cfg.feature_digest is None:
            return torch.zeros(topo.num_nodes, 1)
        path = node_feature_path(
            topo, self.source.map_file(scene, cfg.map_kind), cfg.feature_digest, cfg.feature_dir
        )
        if not path.is_file():
            raise FileNotFoundError(
                f"VLNEnv: no node features {path} for {scene}/{cfg.map_kind} (extractor "
                f"{cfg.feature_digest}); compute them first (topovln.modules.features."
                "map_features, which the vln_eval job runs)"
            )
        feat = np.load(path, allow_pickle=False)
        if feat.ndim != 2 or feat.shape[0] != topo.num_nodes:
            raise ValueError(
                f"{path}: node features of shape {feat.shape} for a map of {topo.num_nodes} nodes"
            )
        return torch.from_numpy(feat.astype(np.float32))

    # --- specs ---------------------------------------------------------------------------------

    def _task_specs(self) -> dict[str, Any]:
        cfg = self.vln_config
        n, e, k, length = self.n_max, self.e_max, cfg.max_plan_nodes, cfg.max_instr_len

        def spec(*shape: int, dtype: torch.dtype = torch.int64) -> Unbounded:
            return Unbounded(shape=shape, dtype=dtype)

        return {
            "map": Composite(
                id=spec(1),
                node_feat=spec(n, self.feat_dim, dtype=torch.float32),
                node_mask=spec(n, dtype=torch.bool),
                edge_index=spec(e, 2),
                edge_cat=spec(e),
                edge_mask=spec(e, dtype=torch.bool),
            ),
            "instr": Composite(tokens=spec(length), mask=spec(length, dtype=torch.bool)),
            "plan": Composite(start=spec(), **self._plan_specs()),
            "ctrl": controller_state_spec(),
            keys.EPISODE_ID: spec(1),
            "task": Composite(
                scene=spec(1),
                id=spec(1),
                episode_index=spec(1),
                goal=spec(2, dtype=torch.float32),
                gt_nodes=spec(k),
            ),
            "metrics": Composite({m: spec(dtype=torch.float32) for m in VLN_METRICS}),
            **({"expert": Composite(action=spec())} if cfg.labels else {}),
        }

    def _plan_specs(self) -> dict[str, Unbounded]:
        k = self.vln_config.max_plan_nodes
        return {
            "nodes": Unbounded(shape=(k,), dtype=torch.int64),
            "length": Unbounded(shape=(1,), dtype=torch.int64),
            "k": Unbounded(shape=(1,), dtype=torch.int64),
        }

    def _make_specs(self) -> None:
        super()._make_specs()
        # The plan and controller state are inputs too: the policy writes them, the env carries.
        self.state_spec = Composite(
            plan=Composite(self._plan_specs()),
            ctrl=controller_state_spec(),
        )

    def _empty_plan(self) -> dict[str, torch.Tensor]:
        return {
            "nodes": torch.full((self.vln_config.max_plan_nodes,), -1, dtype=torch.int64),
            "length": torch.zeros(1, dtype=torch.int64),
            "k": torch.ones(1, dtype=torch.int64),
        }

    # --- episodes ------------------------------------------------------------------------------

    def _next_episode(self) -> tuple[int, Episode]:
        if self.vln_config.sampling == "train":
            i = int(self._rng.integers(len(self.share)))
        else:
            i = self._cursor % len(self.share)
            self._cursor += 1
        return i, self.share[i]

    def _task_reset(self, tensordict: TensorDictBase | None) -> AgentState:
        _, ep = self._next_episode()
        self.episode, self._index = ep, self._positions[ep.episode_id]
        self._episode_keys = self._episode_tensors(ep)
        self._use_house(self.source.house(ep.scene_id))
        self._plan = self._empty_plan()
        self._ctrl = reset_controller_state()
        self._expert_plan = None
        self.motion.reset()
        state = self._checked_pose(np.asarray(ep.start_position), ep.start_heading)
        self._prev_xy = (state.x, state.y)
        self._distance = self.grid.geodesic_distance(state.position, np.asarray(ep.goal_position))
        self._episodes_started += 1
        return state

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        for name, key in (
            ("nodes", keys.PLAN_NODES),
            ("length", keys.PLAN_LENGTH),
            ("k", keys.PLAN_K),
        ):
            value = tensordict.get(key, None)
            if value is not None:
                self._plan[name] = value.reshape(self._plan[name].shape).to(torch.int64).clone()
        carry_controller_state(tensordict, self._ctrl)
        raw = tensordict.get(keys.ACTION)
        if raw.numel() == 1 and int(raw.reshape(-1)[0]) == ACTION_EXPERT:
            tensordict = tensordict.clone(recurse=False)
            tensordict.set(keys.ACTION, torch.tensor(int(self._expert_action()), dtype=raw.dtype))
        self._prev_xy = (self.state.x, self.state.y)
        return super()._step(tensordict)

    def _expert_action(self) -> Action:
        """The plan expert's action towards the carried plan."""
        length = int(self._plan["length"].item())
        if length < 1:
            raise ValueError(
                f"VLNEnv step: action {ACTION_EXPERT} (the plan expert's) needs a plan, but "
                f"{keys.PLAN_LENGTH} is {length}: put a planner before the expert controller"
            )
        plan = tuple(self._plan["nodes"][:length].tolist())
        expert = self._plan_expert()
        if plan != self._expert_plan:
            topo = self._maps[self.episode.scene_id].topo
            expert.reset(topo.positions[list(plan)])
            self._expert_plan = plan
        position = self.state.position
        expert.mark_reached(position)
        return expert.action(position, self.state.heading)

    def _plan_expert(self) -> PlanExpert:
        scene = self.episode.scene_id
        if scene not in self._experts:
            planner = ExpertPlanner(self.grid, self.vln_config.expert)
            self._experts[scene] = PlanExpert(planner, self.vln_config.reach_radius)
        return self._experts[scene]

    def _task_step(self, action: Action, collided: bool) -> tuple[float, bool]:
        self.motion.update(action, self._prev_xy, self.state.position, self.state.heading, collided)
        stop = action == Action.STOP
        if stop or self._steps >= self.vln_config.nav.max_steps:
            self._distance = self.grid.geodesic_distance(
                self.state.position, np.asarray(self.episode.goal_position)
            )
        success = stop and self._distance < self.episode.goal_radius
        return float(success), stop

    def _episode_tensors(self, ep: Episode) -> dict[str, Any]:
        """The observation entries that stay fixed for the whole episode (built once at reset)."""
        cfg = self.vln_config
        m = self._maps[ep.scene_id]
        tokens = [t for t in ep.instruction_tokens if t != 0][: cfg.max_instr_len]
        instr = torch.zeros(cfg.max_instr_len, dtype=torch.int64)
        instr[: len(tokens)] = torch.tensor(tokens, dtype=torch.int64)
        path = ep.node_path(cfg.map_kind)
        gt = torch.full((cfg.max_plan_nodes,), -1, dtype=torch.int64)
        gt[: len(path)] = torch.tensor(path, dtype=torch.int64)
        return {
            "map": {
                "id": m.map_id,
                "node_feat": m.node_feat,
                "node_mask": m.node_mask,
                "edge_index": m.edge_index,
                "edge_cat": self._edge_cat(m, ep),
                "edge_mask": m.edge_mask,
            },
            "instr": {"tokens": instr, "mask": torch.arange(cfg.max_instr_len) < len(tokens)},
            "start": torch.tensor(path[0], dtype=torch.int64),
            keys.EPISODE_ID: torch.tensor([ep.episode_id], dtype=torch.int64),
            "goal": torch.tensor(ep.goal_position, dtype=torch.float32),
            "gt_nodes": gt,
        }

    def _edge_cat(self, m: _MapTensors, ep: Episode) -> torch.Tensor:
        """The map's padded edge categories in the config's frame for episode ``ep``."""
        if self.vln_config.edge_frame == "world":
            return m.edge_cat
        cats = torch.zeros_like(m.edge_cat)
        cats[: len(m.topo.edges)] = torch.from_numpy(m.topo.edge_categories(ep.start_heading))
        return cats

    def _task_observation(self) -> dict[str, Any]:
        fixed, plan = self._episode_keys, self._plan

        def int1(v: int) -> torch.Tensor:
            return torch.tensor([v], dtype=torch.int64)

        metrics = {**self.motion.values, "distance_to_goal": self._distance}
        labels = {}
        if self.vln_config.labels:
            goal = np.asarray(self.episode.goal_position)
            action = self._plan_expert().follower.act(self.state.position, self.state.heading, goal)
            labels["expert"] = {"action": torch.tensor(int(action), dtype=torch.int64)}
        return {
            **labels,
            "map": fixed["map"],
            "instr": fixed["instr"],
            "plan": {
                "start": fixed["start"],
                "nodes": plan["nodes"],
                "length": plan["length"],
                "k": plan["k"],
            },
            "ctrl": dict(self._ctrl),
            keys.EPISODE_ID: fixed[keys.EPISODE_ID],
            "task": {
                "scene": int1(self.house.seed),
                "id": int1(self._episodes_started - 1),
                "episode_index": int1(self._index),
                "goal": fixed["goal"],
                "gt_nodes": fixed["gt_nodes"],
            },
            "metrics": {k: torch.tensor(v, dtype=torch.float32) for k, v in metrics.items()},
        }

    def maps_of(self, scene_id: str) -> TopoMap:
        """The env's map of house ``scene_id``."""
        return self._maps[scene_id].topo

    def restart_episodes(self) -> None:
        """Eval sampling starts its share over at the next reset (to run another agent on the
        same episodes without a new env)."""
        self._cursor = 0
        self._episodes_started = 0

    def num_episodes(self) -> int:
        """Episodes of the split this env runs (all workers': eval shares are slices of them)."""
        return len(self.episodes)
