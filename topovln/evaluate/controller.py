"""Controller evaluation in isolation (the paper's Table 2): success at following random plans.

Tasks (``PlanFollowEnv``): point goals at most 5 m away and random plans of at most 12 nodes in
the agent-generated (AG) and designer ("predefined", the R2R-like graph) maps, in seen (training)
and unseen houses; success = STOP within 1 m (geodesic) of the final node. Every bias setting
("unbiased", "sigma2=5", ...) runs the same episodes: each (house, task) env is reseeded before
each setting.

The run directory receives ``results.json`` (a list of rows, one per (setting, map, split):
``setting``, ``map`` (pointgoal / ag / predefined), ``split`` (seen / unseen), ``success``
(fraction), ``success_ci`` ([low, high], Wilson 95%), ``episodes``, ``spl`` and the means of the
diagnostics ``oscillations``, ``reversals``, ``premature_advances``, ``collisions``, ``steps``,
``path_length``, ``distance_to_goal``, ``shortest_path`` (of the task) and ``progress`` (plan
nodes reached / nodes after the start); ``stopped``, the share of episodes ended by STOP (the
rest ran into the step limit), and where the failures end: ``failures_stopped`` (the share of
failed episodes ended by STOP), ``failures_stuck`` (ran into the step limit having collided on
at least ``STUCK_COLLISION_SHARE`` of their steps: pressed against what the C_low does not see),
``failures_lost`` (the rest: ran into the step limit moving freely) and
``failures_distance_to_goal`` (their mean distance to the final node), null without failures),
``episode_results.json`` (one row per episode: ``setting``, ``split``, ``scene``, ``map``,
``episode``, ``stopped``, ``plan_length`` and its metrics; the same (scene, map, episode) in two
settings or runs with one seed is the same task, so they compare pair by pair:
:mod:`topovln.evaluate.compare`), ``table.md`` (Table 2's layout: success in percent, seen /
unseen) and ``episodes/*.png`` (top-down trajectory over the plan, and panoramas with the chosen
direction). With ``sector_samples``, ``sectors.json`` scores C_high alone on fresh expert
samples of each split (sector accuracy, within one sector, distance error).

Example:
    >>> cfg = ControllerEvalConfig(checkpoint="runs/controller_dagger-.../controller.pt")
    >>> rows = evaluate_controller(cfg, Path("runs/eval"), seed=0)
    >>> [r["success"] for r in rows if r["setting"] == "sigma2=3"]
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn

from topovln import keys
from topovln.devices import check_device, resolve_device
from topovln.envs.plan_follow import EXPERT_K, TASKS, PlanFollowConfig
from topovln.errors import require_at_least
from topovln.evaluate.compare import EPISODES_FILE
from topovln.evaluate.metrics import spl, wilson_interval
from topovln.io import atomic_write_text
from topovln.modules.controller import (
    ControllerConfig,
    HighLevelController,
    check_low_level,
    check_rotation_ensemble,
    ensembled,
)
from topovln.modules.controller.checkpoint import load_controller
from topovln.policies import build_controller_policy, with_env_geometry
from topovln.train.collection import ExpertLocalisation, task_envs
from topovln.train.controller import DaggerConfig, accuracy, expert_samples
from topovln.train.rollouts import EpisodeResult, run_episodes
from topovln.viz.controller import episode_picture
from topovln.world import generate_house
from topovln.world.geometry import N_SECTORS

SPLITS = ("seen", "unseen")
ORACLES = ("none", "localisation", "controller")
MAP_LABELS = {"pointgoal": "Pointgoal", "ag": "AG", "predefined": "Predefined"}
DIAGNOSTICS = (
    "oscillations",
    "reversals",
    "premature_advances",
    "collisions",
    "steps",
    "path_length",
    "distance_to_goal",
    "shortest_path",
)


def setting_name(sigma2: float | None) -> str:
    """ "unbiased" for no bias, else "sigma2=<value>" (e.g. "sigma2=3")."""
    return "unbiased" if sigma2 is None else f"sigma2={sigma2:g}"


@dataclass(frozen=True)
class ControllerEvalConfig:
    """What the controller is evaluated on."""

    checkpoint: str = "controller.pt"
    """The controller file of a DAgger run (``<run>/controller.pt``)."""
    env: PlanFollowConfig = field(default_factory=lambda: DaggerConfig.preset("cpu").env)
    """Tasks and simulator (panoramas as the controller was trained with); expert labels are
    computed only for oracle="controller"."""
    seen_scenes: tuple[int, ...] = (0, 1)
    """Training houses."""
    unseen_scenes: tuple[int, ...] = (10000, 10001)
    """Houses never trained on (the dataset's val_unseen seeds)."""
    episodes: int = 10
    """Episodes per (house, task) and setting (0: none, with ``sector_samples`` only)."""
    sector_samples: int = 0
    """Also score C_high alone on this many fresh expert samples a split (the expert follows
    tasks drawn with this run's seed; DAgger's collection draws its tasks from other seeds, so
    no training saw them): sector accuracy, within one sector, distance error, in
    ``sectors.json`` and table.md. Seen against unseen houses
    tells whether C_high's localisation fails beyond its training houses only. 0: not scored."""
    sigma2s: tuple[float | None, ...] = (None, 5.0, 3.0, 2.0)
    """Bias settings; null is "unbiased"."""
    localisation_threshold: float | None = None
    """Override of the localisation threshold d (m); null keeps the trained controller's."""
    rotation_ensemble: int | None = None
    """Override of the controller's inference-time rotation ensemble (1 = off); null keeps it."""
    mirror_ensemble: bool | None = None
    """Override of whether that ensemble also reads the mirrored inputs; null keeps it."""
    low_level: str | None = None
    """Override of the controller's C_low ("facing", the paper's, "clearance",
    "clearance_memory" or "clearance_memory_moved"; `LOW_LEVEL_CONTROLLERS`); null keeps it.
    The clearance C_lows' camera and body geometry are this env's."""
    oracle: str = "none"
    """Diagnostics: "localisation" replaces C_high's localisation by the privileged one (k = the
    first plan node not reached yet), so failures come from the waypoint directions alone;
    "controller" also replaces its directions by the expert's (phi*, rho*), which measures what
    the rest of the pipeline (bias, C_low, kinematics, step limit) allows; "none": C_high alone."""
    backend: Literal["serial", "parallel"] = "parallel"
    """One process per (house, task) env (ParallelEnv), or all in this process (SerialEnv)."""
    pictures: int = 1
    """Episodes pictured per (setting, split, task), from the split's first house."""
    device: str = "auto"
    """Where the controller runs: "auto" (CUDA when available), "cpu", "cuda", ... (the envs
    stay on the CPU)."""

    def __post_init__(self) -> None:
        check_device(self)
        if not self.checkpoint:
            raise ValueError("ControllerEvalConfig.checkpoint: give the path of a controller.pt")
        if self.backend not in ("serial", "parallel"):
            raise ValueError(
                f"ControllerEvalConfig.backend={self.backend!r}: expected 'serial' or 'parallel'"
            )
        if not self.seen_scenes and not self.unseen_scenes:
            raise ValueError("ControllerEvalConfig: seen_scenes and unseen_scenes are both empty")
        require_at_least(self, 0, "episodes", "sector_samples", "pictures")
        if not self.episodes and not self.sector_samples:
            raise ValueError(
                "ControllerEvalConfig: episodes and sector_samples are both 0: nothing to measure"
            )
        if not self.sigma2s or any(s is not None and not s > 0 for s in self.sigma2s):
            raise ValueError(
                f"ControllerEvalConfig.sigma2s={list(self.sigma2s)}: give values > 0 or null"
            )
        if self.oracle not in ORACLES:
            raise ValueError(
                f"ControllerEvalConfig.oracle={self.oracle!r}: expected one of {ORACLES}"
            )
        check_low_level("ControllerEvalConfig.low_level", self.low_level, allow_none=True)
        check_rotation_ensemble(
            "ControllerEvalConfig.rotation_ensemble", self.rotation_ensemble, allow_none=True
        )
        if self.localisation_threshold is not None and not self.localisation_threshold > 0:
            raise ValueError(
                f"ControllerEvalConfig.localisation_threshold={self.localisation_threshold}: "
                "must be > 0 or null"
            )

    @classmethod
    def preset(cls, name: str) -> ControllerEvalConfig:
        """The tasks and simulator of ``DaggerConfig.preset(name)``."""
        return cls(env=DaggerConfig.preset(name).env)


def evaluate_controller(config: ControllerEvalConfig, out_dir: Path, seed: int) -> list[dict]:
    """Run every setting on every split; write results.json, table.md and pictures (and with
    ``sector_samples``, sectors.json). Returns results.json's rows."""
    out_dir = Path(out_dir)
    ctrl_cfg, c_high = load_controller(config.checkpoint)
    if config.localisation_threshold is not None:
        ctrl_cfg = replace(ctrl_cfg, localisation_threshold=config.localisation_threshold)
    if config.rotation_ensemble is not None:
        ctrl_cfg = replace(ctrl_cfg, rotation_ensemble=config.rotation_ensemble)
    if config.mirror_ensemble is not None:
        ctrl_cfg = replace(ctrl_cfg, mirror_ensemble=config.mirror_ensemble)
    ctrl_cfg = with_env_geometry(ctrl_cfg, config.env.nav, config.low_level)
    device = resolve_device(config.device)
    rows: list[dict[str, Any]] = []
    episodes: list[dict[str, Any]] = []
    sectors: list[dict[str, Any]] = []
    for split, scenes in zip(SPLITS, (config.seen_scenes, config.unseen_scenes), strict=True):
        if not scenes:
            continue
        if config.sector_samples:
            sectors.append(sector_scores(config, ctrl_cfg, c_high, split, scenes, seed))
        if not config.episodes:
            continue
        env = task_envs(config.env, scenes, config.backend, labels=config.oracle == "controller")
        try:
            for sigma2 in config.sigma2s:
                policy = controller_policy(replace(ctrl_cfg, sigma2=sigma2), c_high, config.oracle)
                env.set_seed(seed)
                results = run_episodes(
                    env, policy.to(device), config.episodes, config.pictures, device
                )
                rows += summarize(results, setting_name(sigma2), split)
                episodes += episode_rows(results, setting_name(sigma2), split)
                _pictures(results, scenes[0], setting_name(sigma2), split, config, out_dir)
        finally:
            env.close()
    atomic_write_text(out_dir / "results.json", json.dumps(rows, indent=1) + "\n")
    if episodes:
        atomic_write_text(out_dir / EPISODES_FILE, json.dumps(episodes, indent=0) + "\n")
    table = results_table(rows) if rows else ""
    if sectors:
        atomic_write_text(out_dir / "sectors.json", json.dumps(sectors, indent=1) + "\n")
        table += ("\n" if table else "") + sectors_table(sectors)
    atomic_write_text(out_dir / "table.md", table)
    return rows


def sector_scores(
    config: ControllerEvalConfig,
    ctrl_cfg: ControllerConfig,
    c_high: HighLevelController,
    split: str,
    scenes: tuple[int, ...],
    seed: int,
) -> dict[str, Any]:
    """C_high's accuracy on ``config.sector_samples`` fresh expert samples in ``scenes`` (as a
    `RotationEnsemble` where ``ctrl_cfg.rotation_ensemble`` > 1 or ``ctrl_cfg.mirror_ensemble``,
    as the episodes run it)."""
    dagger = replace(DaggerConfig.preset("cpu"), controller=ctrl_cfg, env=config.env)
    samples = expert_samples(dagger, scenes, config.sector_samples, seed)
    device = next(c_high.parameters()).device  # where an earlier split's episodes moved it
    model = ensembled(c_high, ctrl_cfg.rotation_ensemble, ctrl_cfg.mirror_ensemble)
    scores = accuracy(model.eval(), samples.to(device), "sector")
    return {
        "split": split,
        "scenes": list(scenes),
        "samples": len(samples),
        "rotation_ensemble": ctrl_cfg.rotation_ensemble,
        "mirror_ensemble": ctrl_cfg.mirror_ensemble,
        **{name.removeprefix("sector_"): value for name, value in scores.items()},
    }


def sectors_table(sectors: list[dict[str, Any]]) -> str:
    """C_high alone on fresh expert samples, one line a split."""
    lines = [
        "C_high on fresh expert samples",
        "",
        "| split | houses | samples | sector accuracy % | within one sector % | distance error m |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['split']} | {len(r['scenes'])} | {r['samples']} | {100 * r['phi_accuracy']:.1f} "
        f"| {100 * r['phi_within1']:.1f} | {r['rho_abs_error']:.3f} |"
        for r in sectors
    ]
    return "\n".join(lines) + "\n"


class ExpertDirections(nn.Module):
    """C_high's outputs from the privileged labels: ``forward(phi*, rho*) -> (logits, rho)``, the
    logits a confident one-hot of phi* (sector -1, a finished plan, gives zeros)."""

    def forward(self, phi: torch.Tensor, rho: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        logits = torch.zeros(*phi.shape, N_SECTORS, dtype=rho.dtype, device=rho.device)
        logits.scatter_(-1, phi.clamp(min=0).unsqueeze(-1), 10.0)
        return logits * (phi >= 0).unsqueeze(-1), rho.reshape(*phi.shape, 1)


def controller_policy(
    config: ControllerConfig, c_high: HighLevelController, oracle: str = "none"
) -> TensorDictSequential:
    """The controller policy over ``c_high``, or a diagnostic oracle (see ControllerEvalConfig):
    with "localisation" its k comes from ``("expert", "k")`` before each step and C_high never
    consumes a subgoal itself (max_advances = 0); with "controller" the expert's (phi*, rho*)
    stand in for C_high's outputs as well."""
    if oracle == "none":
        return build_controller_policy(config, c_high)
    policy = build_controller_policy(replace(config, max_advances=0), c_high)
    localise = TensorDictModule(
        ExpertLocalisation(True), in_keys=[keys.PLAN_K, EXPERT_K], out_keys=[keys.PLAN_K]
    )
    if oracle == "localisation":
        return TensorDictSequential(localise, policy)
    directions = TensorDictModule(
        ExpertDirections(),
        in_keys=[keys.EXPERT_PHI, keys.EXPERT_RHO],
        out_keys=[keys.CTRL_PHI_LOGITS, keys.CTRL_RHO],
    )
    return TensorDictSequential(localise, directions, *list(policy)[1:])


# A failure that collided on this share of its steps was pressed against an obstacle, not lost:
# Table 2's stuck episodes collide on 46-87% of their 300 steps, the lost ones on at most 20%.
STUCK_COLLISION_SHARE = 1 / 3


def failure_kind(result: EpisodeResult) -> Literal["stopped", "stuck", "lost"]:
    """How a failed episode ended: a STOP away from the goal, stuck against an
    obstacle at the step limit, or lost (the step limit, moving freely)."""
    if result.stopped:
        return "stopped"
    steps = max(result.metrics["steps"], 1.0)
    return "stuck" if result.metrics["collisions"] >= STUCK_COLLISION_SHARE * steps else "lost"


def summarize(results: list[EpisodeResult], setting: str, split: str) -> list[dict[str, Any]]:
    """One row per task kind present in ``results``."""
    rows = []
    for kind, task in enumerate(TASKS):
        sel = [r for r in results if r.kind == kind]
        if not sel:
            continue
        wins = sum(int(r.metrics["success"]) for r in sel)
        row: dict[str, Any] = {
            "setting": setting,
            "map": task,
            "split": split,
            "episodes": len(sel),
            "success": wins / len(sel),
            "success_ci": list(wilson_interval(wins, len(sel))),
            "spl": float(
                np.mean(
                    [
                        spl(
                            bool(r.metrics["success"]),
                            max(r.metrics["shortest_path"], 1e-6),
                            r.metrics["path_length"],
                        )
                        for r in sel
                    ]
                )
            ),
            "progress": float(
                np.mean([r.metrics["nodes_reached"] / max(r.plan_length - 1, 1) for r in sel])
            ),
        }
        row.update({name: float(np.mean([r.metrics[name] for r in sel])) for name in DIAGNOSTICS})
        failures = [r for r in sel if not r.metrics["success"]]
        row["stopped"] = float(np.mean([r.stopped for r in sel]))
        kinds = [failure_kind(r) for r in failures]
        for name in ("stopped", "stuck", "lost"):
            row[f"failures_{name}"] = kinds.count(name) / len(kinds) if kinds else None
        row["failures_distance_to_goal"] = (
            float(np.mean([r.metrics["distance_to_goal"] for r in failures])) if failures else None
        )
        rows.append(row)
    return rows


def episode_rows(results: list[EpisodeResult], setting: str, split: str) -> list[dict[str, Any]]:
    """The lines of episode_results.json: which task, how it ended, its metrics. ``episode``
    counts each (house, task) env's episodes of this setting from 0: every setting reseeds the
    envs, so (scene, map, episode) is the same task in every setting and run with this seed."""
    seen: Counter[int] = Counter()
    rows = []
    for r in results:
        rows.append(
            {
                "setting": setting,
                "split": split,
                "scene": r.scene,
                "map": TASKS[r.kind],
                "episode": seen[r.env],
                "stopped": r.stopped,
                "plan_length": r.plan_length,
                **{name: float(value) for name, value in r.metrics.items()},
            }
        )
        seen[r.env] += 1
    return rows


def results_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table in the paper's Table 2 layout: success % as seen / unseen."""
    settings = list(dict.fromkeys(r["setting"] for r in rows))
    maps = [m for m in TASKS if any(r["map"] == m for r in rows)]
    cell = {(r["setting"], r["map"], r["split"]): r for r in rows}

    def fmt(setting: str, task: str) -> str:
        parts = []
        for split in SPLITS:
            r = cell.get((setting, task, split))
            parts.append("-" if r is None else f"{100 * r['success']:.1f}")
        return " / ".join(parts)

    lines = [
        "Controller success rate (%), seen / unseen",
        "",
        "| | " + " | ".join(settings) + " |",
        "|---|" + "---|" * len(settings),
    ]
    lines += [
        f"| {MAP_LABELS[m]} | " + " | ".join(fmt(s, m) for s in settings) + " |" for m in maps
    ]
    episodes = sorted({r["episodes"] for r in rows})
    lines += ["", f"Episodes per cell: {', '.join(map(str, episodes))}."]
    return "\n".join(lines) + "\n"


def _pictures(
    results: list[EpisodeResult],
    scene: int,
    setting: str,
    split: str,
    config: ControllerEvalConfig,
    out_dir: Path,
) -> None:
    house = None
    for r in results:
        if r.trace is None or r.scene != scene:
            continue
        house = house or generate_house(scene)
        img = episode_picture(house, r, TASKS[r.kind], config.env.success_radius)
        name = f"{split}_{setting}_{TASKS[r.kind]}_{r.task_id}.png".replace("=", "")
        path = out_dir / "episodes" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if not cv2.imwrite(str(path), img):
            raise OSError(f"could not write {path}")
