"""The integrated VLN evaluation (the paper's Table 3): planner + controller, instruction to STOP.

Every agent (a registered planner and controller, see :mod:`topovln.policies.registry`) runs
every episode of every (map kind, split) once, split between ``VLNEnv`` workers: either each
worker process runs its own copy of the agent beside its env (``inference: workers``; TorchRL's
``MultiSyncCollector`` locally, its ``RayCollector`` with ``collector: {backend: ray}``: each
worker builds its VLNEnv and the agent from the recipe's entry and runs its share), or the
agent's inference is batched here, on ``device``, over a ``ParallelEnv`` of the workers
(``inference: driver``; TorchRL's ``step_and_maybe_reset``), under VLN-CE's rules
(STOP or 500 actions, sliding along walls). Metrics come from the agent's dense trajectory with
VLN-CE's definitions (goal radius 3 m, geodesic distances): SR, OS, NE, SPL, nDTW and SDTW
(consecutive duplicate positions dropped; reference = the ``_gt.json.gz`` locations), plus the
paper's PS (the plan's last node within 3 m of the goal) and CS (the agent stopped within 1 m
of the plan's last node), steps, collisions and path length. Rates have Wilson 95% intervals,
means percentile-bootstrap ones.

The output folder receives ``results.json`` (one row per agent x map x split: ``planner``,
``controller``, ``agent``, ``map``, ``split``, ``episodes``, ``oracle``, ``ps``, ``cs``, ``sr``,
``os``, ``ne``, ``spl``, ``ndtw``, ``sdtw``, ``steps``, ``collisions``, ``path_length`` and
``<metric>_ci``; rates are fractions), ``episode_results.json`` (one row per agent and episode:
``agent``, ``map``, ``split``, ``episode_id``, ``scene``, ``stopped`` and its metrics; two runs
or agents pair episode by episode with :mod:`topovln.evaluate.compare`), ``table.md`` (Table 3's
layout; oracle rows marked as diagnostics), ``predictions/<agent>_<map>_<split>.json`` in
VLN-CE's leaderboard format (``{episode_id: [{"position": [x, y, z], "heading": h, "stop":
bool}, ...]}``, one entry per step from the start pose, positions in the episode files' y-up
frame, heading the rotation about +y as in the episode files' quaternions, ``stop`` true only on
the last entry of an episode ended by STOP) and ``images/`` / ``videos/`` of a few episodes per
cell.

Example:
    >>> config = VLNEvalConfig(agents=(AgentEntry(PlannerSpec("shortest_path"),
    ...                                           ControllerSpec("expert")),))
    >>> result = evaluate_vln(config, dataset_config, Path("runs/vln"), seed=0)  # doctest: +SKIP
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import json
import math
import re
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.collectors import BaseCollector
from torchrl.envs import EnvBase, ParallelEnv, SerialEnv, Transform, TransformedEnv

from topovln.collectors import CollectorBackend, next_batch, open_collector
from topovln.data.config import DatasetConfig
from topovln.data.episode import Episode
from topovln.data.files import SPLITS, load_ground_truth, load_vocab
from topovln.data.source import DatasetMaps
from topovln.data.vlnce import world_to_vlnce
from topovln.devices import check_device, resolve_device
from topovln.envs import NavEnvConfig
from topovln.envs.rollout import (
    EpisodeRun,
    WithoutTransients,
    call_workers,
    collect_episodes,
    env_inputs,
    rollout_episodes,
)
from topovln.envs.vln import VLNEnv, VLNEnvConfig, episodes_of_worker
from topovln.errors import require_at_least
from topovln.evaluate.compare import EPISODES_FILE
from topovln.evaluate.metrics import (
    DTW_THRESHOLD,
    bootstrap_interval,
    ndtw,
    path_length,
    spl,
    wilson_interval,
)
from topovln.io import atomic_write_text
from topovln.maps import MAP_KINDS, NodePanoramaBank
from topovln.modules.features import build_extractor
from topovln.policies.registry import (
    AgentContext,
    BuiltController,
    BuiltPlanner,
    BuiltPolicy,
    ControllerSpec,
    PlannerSpec,
    PolicySpec,
    build_controller_component,
    build_planner_component,
    build_policy_component,
)
from topovln.policies.vln import build_vln_policy
from topovln.sim import PanoramaConfig, SimConfig
from topovln.train.planner_data import dataset_map_features
from topovln.viz.vln import EpisodeView, episode_picture, episode_video
from topovln.world import NavGrid

CONTROLLER_RADIUS = 1.0  # CS: stopped within this geodesic distance of the plan's last node
RATES = ("ps", "cs", "sr", "os")
MEANS = ("ne", "spl", "ndtw", "sdtw", "steps", "collisions", "path_length")
MAP_LABELS = {"ag": "AG", "predefined": "Predefined"}
# The env and plan panoramas of agents that do not say (oracles): the cpu controller's.
DEFAULT_PANO_SIZE, DEFAULT_DEPTH_SCALE = (32, 96), 15.0
INFERENCE = ("auto", "driver", "workers")
# Frames each collector worker steps per batch (an episode runs over several batches).
COLLECTOR_FRAMES_PER_WORKER = 64


@dataclass(frozen=True)
class AgentEntry:
    """One evaluated agent: a planner and a controller, or an end-to-end policy (no map)."""

    planner: PlannerSpec | None = None
    """The planner (with ``controller``)."""
    controller: ControllerSpec | None = None
    """The controller (with ``planner``)."""
    policy: PolicySpec | None = None
    """An end-to-end policy instead of planner + controller."""

    def __post_init__(self) -> None:
        modular = self.planner is not None and self.controller is not None
        if (self.policy is None) != modular or (
            self.policy is not None and (self.planner or self.controller)
        ):
            raise ValueError(
                "vln_eval agent: give either planner and controller, or policy alone "
                f"(got planner={self.planner}, controller={self.controller}, policy={self.policy})"
            )


@dataclass(frozen=True)
class VLNEvalConfig:
    """What vln_eval runs."""

    dataset: str = "data/topovln-cpu"
    """Dataset folder."""
    maps_cache: str = "cache/maps"
    """Map store of the dataset's maps (planner and controller read the same maps)."""
    agents: tuple[AgentEntry, ...] = ()
    """The agents, in table order."""
    imports: tuple[str, ...] = ()
    """Python modules (dotted names or ``.py`` files) imported first: where your own planners
    and controllers register themselves (``topovln.policies.registry``)."""
    kinds: tuple[str, ...] = ("ag", "predefined")
    """Map kinds."""
    splits: tuple[str, ...] = ("val_seen", "val_unseen")
    """Splits."""
    episodes: int = 0
    """The first this many episodes of each split (0: all)."""
    episode_ids: tuple[int, ...] = ()
    """Only these episodes (empty: as ``episodes`` says)."""
    episode_stride: int = 1
    """Every this-many-th of the selected episodes, in file order, before ``episodes`` caps
    them: a subset spread over all of a split's houses (1: every episode)."""
    max_steps: int = 500
    """Actions before an episode is truncated (VLN-CE: 500)."""
    sliding: bool = True
    """A blocked FORWARD slides along the wall (VLN-CE; the controller is trained with it)."""
    max_plan_nodes: int = 21
    """Plan axis Kmax: planners decode at most Kmax - 1 steps, the controller carries Kmax."""
    workers: int = 2
    """VLNEnv workers (each runs its share of the episodes)."""
    backend: Literal["parallel", "serial"] = "parallel"
    """With the local collector and inference in the driver: one process per worker
    (ParallelEnv) or all in this process (SerialEnv)."""
    collector: CollectorBackend = field(default_factory=CollectorBackend)
    """Where the workers run: "local" (this machine) or "ray" (one Ray actor per worker)."""
    inference: Literal["auto", "driver", "workers"] = "auto"
    """Where the agents run. "driver": this process, batched over every worker's observations
    on ``device`` (one GPU serves all the envs); "workers": each worker process or Ray actor
    builds its own copy of the agent and runs it on its CPU beside its env (TorchRL's
    MultiSyncCollector locally), so every core works and ``device`` is unused; "auto": workers
    on Ray or when ``device`` resolves to the CPU, the driver on a GPU."""
    pictures: int = 2
    """Episodes pictured per (agent, map, split)."""
    videos: int = 1
    """Agents whose first pictured episode of each (map, split) also gets a video (in order)."""
    confidence: float = 0.95
    """Confidence level of the intervals."""
    bootstrap_resamples: int = 1000
    """Bootstrap resamples of the non-rate intervals."""
    threads: int = 0
    """torch intra-op threads of the policy (0 keeps torch's default)."""
    device: str = "auto"
    """Where the policies run: "auto" (CUDA when available), "cpu", "cuda", ... The envs and the
    panorama banks stay on the CPU (SAPIEN renders there); each step's inputs move across."""

    def __post_init__(self) -> None:
        check_device(self)
        if isinstance(self.episode_stride, bool) or not isinstance(self.episode_stride, int):
            raise ValueError(
                f"VLNEvalConfig.episode_stride={self.episode_stride!r}: expected an integer"
            )
        require_at_least(self, 1, "episode_stride")
        for name, values, allowed in (
            ("kinds", self.kinds, MAP_KINDS),
            ("splits", self.splits, SPLITS),
        ):
            if not values or any(v not in allowed for v in values):
                raise ValueError(
                    f"VLNEvalConfig.{name}={list(values)}: expected a non-empty list from "
                    f"{list(allowed)}"
                )
        if self.backend not in ("parallel", "serial"):
            raise ValueError(
                f"VLNEvalConfig.backend={self.backend!r}: expected 'parallel' or 'serial'"
            )
        if self.inference not in INFERENCE:
            raise ValueError(
                f"VLNEvalConfig.inference={self.inference!r}: expected one of {list(INFERENCE)}"
            )
        if self.collector.backend == "ray" and self.inference == "driver":
            raise ValueError(
                "VLNEvalConfig: inference='driver' runs the agents in this process; "
                "collector.backend='ray' runs them on the Ray actors: choose one"
            )
        if self.backend == "serial" and (
            self.collector.backend == "ray" or self.inference == "workers"
        ):
            raise ValueError(
                "VLNEvalConfig: backend='serial' runs the workers in this process; "
                f"collector.backend={self.collector.backend!r} with inference="
                f"{self.inference!r} runs them in worker processes: choose one"
            )
        for name in ("max_steps", "workers", "max_plan_nodes", "bootstrap_resamples"):
            if getattr(self, name) < 1:
                raise ValueError(f"VLNEvalConfig.{name}={getattr(self, name)}: must be >= 1")
        for name in ("episodes", "pictures", "videos"):
            if getattr(self, name) < 0:
                raise ValueError(f"VLNEvalConfig.{name}={getattr(self, name)}: must be >= 0")


def dedup(points: np.ndarray) -> np.ndarray:
    """Points with consecutive duplicates dropped (VLN-CE's nDTW query)."""
    keep = np.ones(len(points), dtype=bool)
    keep[1:] = np.any(np.abs(np.diff(points, axis=0)) > 1e-9, axis=1)
    return points[keep]


def run_metrics(
    run: EpisodeRun,
    episode: Episode,
    grid: NavGrid,
    reference: np.ndarray,
    plan_xy: np.ndarray | None,
) -> dict[str, float | None]:
    """VLN-CE metrics of one run plus PS / CS; ``reference`` is the ground-truth locations,
    ``plan_xy`` the plan's node positions (None for an agent without a plan: PS / CS None)."""
    goal = np.asarray(episode.goal_position, dtype=np.float64)
    radius = episode.goal_radius
    final = run.positions[-1]
    ne = grid.geodesic_distance(final, goal)
    success = run.stopped and ne < radius
    taken = path_length(run.positions)
    nd = ndtw(dedup(run.positions), reference, DTW_THRESHOLD)
    points = dedup(run.positions)
    field, clear = grid.field_distances(points, goal, radius)
    oracle = bool((field[clear] < radius).any()) or any(
        grid.geodesic_distance(p, goal) < radius for p in points[~clear]
    )
    last = plan_xy[-1] if plan_xy is not None else None
    return {
        "ps": None if last is None else float(grid.geodesic_distance(last, goal) < radius),
        "cs": None
        if last is None
        else float(run.stopped and grid.geodesic_distance(final, last) < CONTROLLER_RADIUS),
        "sr": float(success),
        "os": float(oracle or success),
        "ne": ne,
        "spl": spl(success, max(episode.geodesic_distance, 1e-6), taken),
        "ndtw": nd,
        "sdtw": float(success) * nd,
        "steps": float(len(run.positions) - 1),
        "collisions": float(run.collisions),
        "path_length": taken,
    }


def summarize_rows(
    metrics: Sequence[Mapping[str, float]],
    rng: np.random.Generator,
    confidence: float,
    resamples: int,
) -> dict[str, Any]:
    """Means with ``<name>_ci`` intervals: Wilson for ``RATES``, bootstrap for ``MEANS``; a
    metric that is None (PS / CS of an agent without a plan) stays None."""
    out: dict[str, Any] = {"episodes": len(metrics)}
    for name in (*RATES, *MEANS):
        if any(m[name] is None for m in metrics):
            out[name], out[f"{name}_ci"] = None, None
            continue
        values = np.array([m[name] for m in metrics], dtype=np.float64)
        out[name] = float(values.mean())
        if name in RATES:
            out[f"{name}_ci"] = list(wilson_interval(int(values.sum()), len(values), confidence))
        else:
            out[f"{name}_ci"] = list(bootstrap_interval(values, rng, confidence, resamples))
    return out


def leaderboard_entries(run: EpisodeRun) -> list[dict[str, Any]]:
    """The run in VLN-CE's r2r leaderboard format (see the module docstring)."""
    n = len(run.positions)
    return [
        {
            "position": world_to_vlnce(p),
            "heading": math.remainder(float(h) - math.pi / 2, 2 * math.pi),
            "stop": bool(run.stopped and i == n - 1),
        }
        for i, (p, h) in enumerate(zip(run.positions, run.headings, strict=True))
    ]


def slug(text: str) -> str:
    """A file-name-safe version of a label."""
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower()


@dataclass
class Agent:
    """A built agent: a planner and a controller, or an end-to-end policy; its rows' label."""

    planner: BuiltPlanner | None = None
    controller: BuiltController | None = None
    policy: BuiltPolicy | None = None

    @property
    def label(self) -> str:
        if self.policy is not None:
            return f"{self.policy.label} (end-to-end)"
        return f"{self.planner.label} + {self.controller.label}"

    @property
    def oracle(self) -> bool:
        if self.policy is not None:
            return self.policy.oracle
        return self.planner.oracle or self.controller.oracle

    @property
    def uses_map(self) -> bool:
        return self.policy is None

    def build_policy(self, bank_of: Callable[[], NodePanoramaBank]) -> TensorDictModuleBase:
        """The policy that runs the agent (``bank_of()`` gives the plan panoramas' bank)."""
        if self.policy is not None:
            return self.policy.module
        return build_vln_policy(self.planner.module, self.controller.module, bank_of())


def build_agent(entry: AgentEntry, context: AgentContext) -> Agent:
    if entry.policy is not None:
        return Agent(policy=build_policy_component(entry.policy, context))
    return Agent(
        build_planner_component(entry.planner, context),
        build_controller_component(entry.controller, context),
    )


@dataclass(frozen=True)
class EnvNeeds:
    """What an agent needs from the env; None where any value serves (oracles)."""

    pano_size: tuple[int, int] | None
    feature_digest: str | None
    feature_dir: str | None
    max_instr_len: int | None
    edge_frame: str | None

    @classmethod
    def of(cls, agent: Agent) -> EnvNeeds:
        if agent.policy is not None:
            return cls(agent.policy.pano_size, None, None, None, None)
        fcfg = agent.planner.feature_config
        return cls(
            agent.controller.pano_size,
            agent.planner.feature_digest,
            fcfg.cache_dir if fcfg is not None else None,
            agent.planner.max_instr_len,
            agent.planner.edge_frame,
        )

    def filled(self, others: Sequence[EnvNeeds]) -> EnvNeeds:
        """Fields left open take the first other agent's value, so oracle agents share the
        learned agents' env (one env per distinct value set, not per agent)."""
        values = {}
        for name in self.__dataclass_fields__:
            mine = getattr(self, name)
            values[name] = (
                mine
                if mine is not None
                else next((getattr(o, name) for o in others if getattr(o, name) is not None), None)
            )
        return EnvNeeds(**values)


def env_config(
    config: VLNEvalConfig, needs: EnvNeeds, kind: str, split: str, episode_ids
) -> VLNEnvConfig:
    """The VLNEnv of ``needs`` (defaults: the cpu controller's 32 x 96 panoramas, no node
    features, 128 tokens)."""
    h, w = needs.pano_size or DEFAULT_PANO_SIZE
    nav = NavEnvConfig(
        sim=SimConfig(pano=PanoramaConfig(height=h, width=w), sliding=config.sliding),
        max_steps=config.max_steps,
    )
    return VLNEnvConfig(
        nav=nav,
        dataset=config.dataset,
        maps_cache=config.maps_cache,
        split=split,
        map_kind=kind,
        episode_ids=tuple(episode_ids),
        max_plan_nodes=config.max_plan_nodes,
        max_instr_len=needs.max_instr_len or 128,
        feature_digest=needs.feature_digest,
        feature_dir=needs.feature_dir or "cache/node_feat",
        edge_frame=needs.edge_frame or "world",
    )


def agent_bank(
    source: DatasetMaps,
    agent: Agent,
    kind: str,
    scenes: Sequence[str],
    env: VLNEnvConfig,
    cache: dict | None = None,
) -> NodePanoramaBank:
    """The node panoramas the agent's controller reads (its size and depth scale; an oracle
    controller's: the observation size, depth / 15 m); ``cache`` keeps one bank per (size,
    depth scale) for the agents that share an env."""
    pano = env.nav.sim.pano
    size = agent.controller.pano_size or (pano.height, pano.width)
    depth_scale = agent.controller.depth_scale or DEFAULT_DEPTH_SCALE
    cache = {} if cache is None else cache
    if (size, depth_scale) not in cache:
        cache[size, depth_scale] = source.panorama_bank(scenes, kind, depth_scale, size)
    return cache[size, depth_scale]


def make_env(
    config: VLNEnvConfig,
    dataset: DatasetConfig,
    n: int,
    backend: str,
    first_worker: int = 0,
    workers: int | None = None,
) -> SerialEnv | ParallelEnv:
    """``n`` VLNEnv workers ``first_worker, ...`` of ``workers`` (default ``n``) in one batched
    env: a ParallelEnv or (``backend="serial"``) a SerialEnv."""
    makers = [
        functools.partial(VLNEnv, config, dataset, worker=w, workers=workers or n)
        for w in range(first_worker, first_worker + n)
    ]
    return (ParallelEnv if backend == "parallel" else SerialEnv)(n, makers)


def ensure_node_features(source: DatasetMaps, agent: Agent, kinds: Sequence[str], scenes) -> None:
    """Compute (or find cached) the node features the agent's planner reads."""
    fcfg = agent.planner.feature_config if agent.planner is not None else None
    if fcfg is None:
        return
    extractor = build_extractor(fcfg)
    if extractor.digest != agent.planner.feature_digest:
        raise ValueError(
            f"planner {agent.planner.label}: node features changed since training (checkpoint "
            f"{agent.planner.feature_digest}, configured extractor {extractor.digest})"
        )
    for scene in scenes:
        for kind in kinds:
            dataset_map_features(source, scene, kind, extractor, fcfg.cache_dir)


@dataclass
class VLNEvalResult:
    rows: list[dict[str, Any]]
    runs: dict[tuple[str, str, str], list[EpisodeRun]]


def evaluate_vln(
    config: VLNEvalConfig,
    source: DatasetMaps,
    out_dir: Path,
    seed: int,
    log_image: Callable[[str, np.ndarray], None] | None = None,
    log_video: Callable[[str, np.ndarray], None] | None = None,
) -> VLNEvalResult:
    """Run every agent on every (map kind, split); write the files of the module docstring.
    ``log_image`` / ``log_video`` receive the pictures (RGB) and videos (RGB frames)."""
    if not config.agents:
        raise ValueError("VLNEvalConfig.agents is empty: list the planner + controller pairs")
    if config.threads:
        torch.set_num_threads(config.threads)
    for module in config.imports:
        import_components(module)
    out_dir = Path(out_dir)
    vocab = load_vocab(config.dataset)
    rng = np.random.default_rng(seed)
    rows: list[dict[str, Any]] = []
    per_episode: list[dict[str, Any]] = []
    runs_out: dict[tuple[str, str, str], list[EpisodeRun]] = {}
    for kind in config.kinds:
        context = AgentContext(kind, config.max_plan_nodes, vocab)
        # Agents without a map run once, on the first kind's episodes (their rows say so).
        entries = [e for e in config.agents if e.policy is None or kind == config.kinds[0]]
        agents = [build_agent(entry, context) for entry in entries]
        labels = [a.label for a in agents]
        if len(set(labels)) != len(labels):
            raise ValueError(f"vln_eval: agents repeat: {labels} (give planner/controller labels)")
        for split in config.splits:
            episodes = {ep.episode_id: ep for ep in _selected(source, split, config)}
            gt = load_ground_truth(config.dataset, split)
            runs = _run_agents(config, source, entries, agents, context, split, episodes)
            for index, (agent, agent_runs) in enumerate(zip(agents, runs, strict=True)):
                runs_out[(agent.label, kind, split)] = agent_runs
                metrics = [
                    run_metrics(
                        r,
                        episodes[r.episode_id],
                        source.grid(episodes[r.episode_id].scene_id),
                        np.asarray(gt[r.episode_id].locations, dtype=np.float64),
                        source.maps(episodes[r.episode_id].scene_id)[kind].positions[r.plan]
                        if agent.uses_map
                        else None,
                    )
                    for r in agent_runs
                ]
                rows.append(
                    {
                        "agent": agent.label,
                        "planner": agent.planner.label if agent.uses_map else None,
                        "controller": agent.controller.label if agent.uses_map else None,
                        "policy": agent.policy.label if not agent.uses_map else None,
                        "map": kind,
                        "uses_map": agent.uses_map,
                        "split": split,
                        "oracle": agent.oracle,
                        "skipped": len(episodes) - len(agent_runs),
                        **summarize_rows(
                            metrics, rng, config.confidence, config.bootstrap_resamples
                        ),
                    }
                )
                per_episode += [
                    {
                        "agent": agent.label,
                        "map": kind,
                        "split": split,
                        "episode_id": r.episode_id,
                        "scene": episodes[r.episode_id].scene_id,
                        "stopped": r.stopped,
                        **m,
                    }
                    for r, m in zip(agent_runs, metrics, strict=True)
                ]
                name = f"{slug(agent.label)}_{kind}_{split}"
                entries = {str(r.episode_id): leaderboard_entries(r) for r in agent_runs}
                atomic_write_text(
                    out_dir / "predictions" / f"{name}.json", json.dumps(entries) + "\n"
                )
                media = (source, kind, split, agent, agent_runs, episodes, config, index)
                _media(*media, log_image, log_video)
    atomic_write_text(out_dir / "results.json", json.dumps(rows, indent=1) + "\n")
    atomic_write_text(out_dir / EPISODES_FILE, json.dumps(per_episode, indent=0) + "\n")
    atomic_write_text(out_dir / "table.md", results_table(rows, config.splits))
    return VLNEvalResult(rows, runs_out)


def _run_agents(
    config: VLNEvalConfig,
    source: DatasetMaps,
    entries: Sequence[AgentEntry],
    agents: list[Agent],
    context: AgentContext,
    split: str,
    episodes: Mapping[int, Episode],
) -> list[list[EpisodeRun]]:
    """Each agent's runs (by episode id) of ``episodes``; agents whose needs agree share one
    batched env, restarted between them (with inference in the workers: one collector per
    agent)."""
    kind = context.map_kind
    scenes = sorted({ep.scene_id for ep in episodes.values()})
    needs = [EnvNeeds.of(a) for a in agents]
    groups: dict[EnvNeeds, list[int]] = {}
    for i, n in enumerate(needs):
        groups.setdefault(n.filled(needs), []).append(i)
    out: list[list[EpisodeRun]] = [[] for _ in agents]
    workers = min(config.workers, len(episodes))
    record = math.ceil(config.pictures / workers) if config.pictures else 0
    device = resolve_device(config.device)
    for group_needs, members in groups.items():
        for i in members:
            ensure_node_features(source, agents[i], [kind], scenes)
        env_cfg = env_config(config, group_needs, kind, split, tuple(episodes))
        if in_workers(config, device):
            policies = [agents[i].policy for i in members]
            states = [p.state if p is not None else None for p in policies]
            n, inputs = probe_env(env_cfg, source.config, states)
            shares = [episodes_of_worker(n, w, workers) for w in range(workers)]
            for i, state, reads in zip(members, states, inputs, strict=True):
                remote = RemoteAgent(
                    config, source.config, entries[i], context, env_cfg, scenes, state, reads
                )
                runs = collector_runs(remote, shares, record)
                out[i] = sorted(runs, key=lambda r: r.episode_id)
            continue
        env = make_env(env_cfg, source.config, workers, config.backend)
        try:
            n = call_workers(env, "num_episodes")[0]
            shares = [episodes_of_worker(n, w, workers) for w in range(workers)]
            banks: dict = {}
            for i in members:
                call_workers(env, "restart_episodes")
                agent = agents[i]
                policy = agent.build_policy(
                    functools.partial(agent_bank, source, agent, kind, scenes, env_cfg, banks)
                )
                state = agent.policy.state if agent.policy is not None else None
                agent_env = TransformedEnv(env, state) if state is not None else env
                runs = rollout_episodes(agent_env, policy.to(device), shares, record, device)
                out[i] = sorted(runs, key=lambda r: r.episode_id)
        finally:
            env.close()
    return out


@dataclass(frozen=True)
class RemoteAgent:
    """What a worker process or Ray actor needs to build its env and the agent itself (no
    module or map crosses to it): the recipe, the dataset's build config, the agent's entry
    and context, the env transform that carries an end-to-end agent's recurrent state (None:
    none) and the keys the env reads at a step (the policy's other outputs are dropped in the
    worker; None: all kept)."""

    config: VLNEvalConfig
    dataset: DatasetConfig
    entry: AgentEntry
    context: AgentContext
    env_config: VLNEnvConfig
    scenes: Sequence[str]
    state: Transform | None = None
    env_inputs: frozenset | None = None

    def make_env(self, worker: int, workers: int) -> EnvBase:
        """Worker ``worker``'s VLNEnv (its episode share) with the agent's state carrier, batched
        [1] as the policies expect (in the worker's process: a ``SerialEnv``)."""
        env = make_env(
            self.env_config, self.dataset, 1, "serial", first_worker=worker, workers=workers
        )
        return TransformedEnv(env, self.state.clone()) if self.state is not None else env

    def make_policy(self) -> TensorDictModuleBase:
        """The agent's policy, built in the worker as the driver builds it."""
        for module in self.config.imports:
            import_components(module)
        if self.config.threads:
            torch.set_num_threads(self.config.threads)
        agent = build_agent(self.entry, self.context)
        source = DatasetMaps(self.config.dataset, self.dataset, self.config.maps_cache)
        kind, scenes = self.context.map_kind, self.scenes
        policy = agent.build_policy(
            functools.partial(agent_bank, source, agent, kind, scenes, self.env_config)
        )
        return policy if self.env_inputs is None else WithoutTransients(policy, self.env_inputs)


def in_workers(config: VLNEvalConfig, device: torch.device) -> bool:
    """Whether the agents run in the worker processes (``config.inference``) or in this one."""
    if config.inference == "auto":
        on_cpu = config.backend == "parallel" and device.type == "cpu"
        return config.collector.backend == "ray" or on_cpu
    return config.inference == "workers"


def probe_env(
    config: VLNEnvConfig, dataset: DatasetConfig, states: Sequence[Transform | None]
) -> tuple[int, list[frozenset]]:
    """How many episodes the VLNEnv workers of ``config`` share (those with a usable plan), and
    for each agent's ``states`` carrier (None: none) the keys its env reads at a step; one
    probe env for them all."""
    probe = VLNEnv(config, dataset)
    try:
        inputs = [
            env_inputs(TransformedEnv(probe, s.clone()) if s is not None else probe) for s in states
        ]
        return probe.num_episodes(), inputs
    finally:
        probe.close()


def collector_runs(agent: RemoteAgent, shares: Sequence[int], record: int = 0) -> list[EpisodeRun]:
    """The agent's runs through a collector on ``agent.config.collector`` (Ray actors, or
    local worker processes), one worker per share, each building its env and policy: worker
    ``w`` runs its first ``shares[w]`` episodes (with :func:`episodes_of_worker`'s shares,
    every episode once), its frames cut into runs here; the first ``record`` runs of each
    worker keep their panoramas."""
    collector = agent_collector(agent, len(shares))
    try:
        return collect_episodes(collector_batches(collector), shares, record)
    finally:
        collector.shutdown()


def agent_collector(agent: RemoteAgent, workers: int) -> BaseCollector:
    """A collector on ``agent.config.collector`` whose ``workers`` workers each build their
    env share and the agent, ``COLLECTOR_FRAMES_PER_WORKER`` frames a worker a batch."""
    return open_collector(
        agent.config.collector,
        [functools.partial(agent.make_env, w, workers) for w in range(workers)],
        None,
        [agent.make_policy] * workers,
        workers * COLLECTOR_FRAMES_PER_WORKER,
        next_obs=True,
    )


def collector_batches(collector: BaseCollector) -> Iterator[TensorDictBase]:
    """The collector's batches (a lost worker raises ``CollectorWorkerLost``)."""
    batches = iter(collector)
    while True:
        yield next_batch(batches)


def import_components(module: str) -> None:
    """Import a module (dotted name, or a ``.py`` file) so its components register."""
    if module.endswith(".py"):
        path = Path(module)
        if not path.is_file():
            raise FileNotFoundError(f"vln_eval imports: {path} does not exist")
        spec = importlib.util.spec_from_file_location(f"topovln_user_{path.stem}", path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod  # env workers never need it; Ray workers import it too
        spec.loader.exec_module(mod)
    else:
        importlib.import_module(module)


def _selected(source: DatasetMaps, split: str, config: VLNEvalConfig) -> list[Episode]:
    episodes = source.episodes(split)
    if config.episode_ids:
        wanted = set(config.episode_ids)
        missing = sorted(wanted - {ep.episode_id for ep in episodes})
        if missing:
            raise ValueError(
                f"vln_eval: episode ids {missing} are not in split {split!r} of {config.dataset}"
            )
        episodes = [ep for ep in episodes if ep.episode_id in wanted]
    episodes = episodes[:: config.episode_stride]
    return episodes[: config.episodes] if config.episodes else episodes


def _media(source, kind, split, agent, runs, eps, config, index, log_image, log_video) -> None:
    if not config.pictures or log_image is None:
        return
    recorded = [r for r in runs if r.rgb is not None][: config.pictures]
    for i, r in enumerate(recorded):
        ep = eps[r.episode_id]
        view = EpisodeView(
            title=(
                f"{agent.label} | {MAP_LABELS[kind]} {split} | episode {r.episode_id} | "
                f"{'STOP' if r.stopped else 'step limit'} after {len(r.positions) - 1} steps"
            ),
            instruction=ep.instruction_text,
            plan_nodes=r.plan,
            trajectory=r.positions,
            reference=ep.reference_xy,
            goal=ep.goal_position,
            goal_radius=ep.goal_radius,
        )
        house, topo = source.house(ep.scene_id), source.maps(ep.scene_id)[kind]
        name = f"vln/{slug(agent.label)}/{kind}_{split}_{r.episode_id}"
        log_image(name, episode_picture(house, topo, view)[..., ::-1].copy())
        if i == 0 and index < config.videos and log_video is not None:
            log_video(name, episode_video(house, topo, view, r.rgb))


def _fmt(row: dict[str, Any] | None, name: str) -> str:
    if row is None or row[name] is None:
        return "-"
    value = row[name]
    return f"{value:.2f}" if name == "ne" else f"{100 * value:.1f}"


def results_table(rows: list[dict[str, Any]], splits: Sequence[str]) -> str:
    """Markdown in Table 3's layout: per map kind, a row per agent with PS, CS, SR, OS, NE and
    SPL for each split; SR with its 95% interval; oracle rows marked as diagnostics."""
    names = ("ps", "cs", "sr", "os", "ne", "spl")
    heads = {"ps": "PS", "cs": "CS", "sr": "SR", "os": "OS", "ne": "NE m", "spl": "SPL"}
    index = {(r["agent"], r["map"], r["split"]): r for r in rows}
    agents = list(dict.fromkeys(r["agent"] for r in rows))
    oracle = {r["agent"]: r["oracle"] for r in rows}
    lines = [
        "| Map | Agent | " + " | ".join(f"{s} {heads[n]}" for s in splits for n in names) + " |",
        "|" + "---|" * (2 + len(splits) * len(names)),
    ]
    for kind in dict.fromkeys(r["map"] for r in rows):
        for agent in agents:
            cells = []
            for split in splits:
                r = index.get((agent, kind, split))
                for n in names:
                    cell = _fmt(r, n)
                    if n == "sr" and r is not None:
                        lo, hi = r["sr_ci"]
                        cell += f" [{100 * lo:.0f}, {100 * hi:.0f}]"
                    cells.append(cell)
            if not any(index.get((agent, kind, split)) for split in splits):
                continue
            label = f"{agent} (diagnostic)" if oracle[agent] else agent
            lines.append(f"| {MAP_LABELS[kind]} | {label} | " + " | ".join(cells) + " |")
    counts = sorted({(r["map"], r["split"], r["episodes"]) for r in rows})
    lines += [
        "",
        "Rates in %, NE in metres; SR with its Wilson 95% interval. PS: the plan's last node "
        "within 3 m of the goal; CS: stopped within 1 m of the plan's last node. Diagnostic "
        "rows use privileged information (ground-truth plan or expert controller). End-to-end "
        "agents use no map: they run once, on the first map kind's episodes, and have no PS / "
        "CS. Episodes: " + ", ".join(f"{MAP_LABELS[k]} {s}: {n}" for k, s, n in counts) + ".",
    ]
    return "\n".join(lines) + "\n"
