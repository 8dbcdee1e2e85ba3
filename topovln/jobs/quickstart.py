"""``job: quickstart``: the whole pipeline on the built-in benchmark, small enough for a laptop.

Stages: generate a few houses and render their pictures; random-walk rollouts through a TorchRL
``Collector`` over ``ParallelEnv`` (throughput logged); then every recipe listed in ``stages``
(maps, dataset, training, evaluation, ...) runs in order inside this run, each with its own
overrides, logging under its own prefix. A ``vln_eval`` stage's SR and SPL are printed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from torchrl.collectors import Collector

from topovln.envs import EnvPoolConfig, NavEnv, NavEnvConfig, make_batched_env
from topovln.recipes import Recipe, get_job, load_recipe, register_job
from topovln.tracking import Run
from topovln.viz.pictures import render_pictures
from topovln.world import generate_house, save_house, scene_id


@dataclass(frozen=True)
class StageConfig:
    """One recipe run as a stage of the pipeline."""

    recipe: str
    """Path of the recipe file."""
    overrides: tuple[str, ...] = ()
    """``key=value`` overrides applied to it."""


@dataclass(frozen=True)
class RolloutConfig:
    """Random-walk rollouts through batched environments."""

    pool: EnvPoolConfig = field(default_factory=EnvPoolConfig)
    frames: int = 200
    """Total frames to collect (over all workers)."""
    frames_per_batch: int = 50

    def __post_init__(self) -> None:
        if self.frames < 1 or self.frames_per_batch < 1:
            raise ValueError(
                f"RolloutConfig: frames={self.frames} and frames_per_batch="
                f"{self.frames_per_batch} must be >= 1"
            )


@dataclass(frozen=True)
class QuickstartConfig:
    """The quickstart pipeline."""

    scene_seeds: tuple[int, ...] = (0, 1)
    """Houses generated, saved and pictured."""
    picture_points: int = 2
    """Panoramas rendered per house."""
    env: NavEnvConfig = field(default_factory=NavEnvConfig)
    rollouts: RolloutConfig = field(default_factory=RolloutConfig)
    stages: tuple[StageConfig, ...] = ()
    """Recipes run after the rollouts, in order."""

    def __post_init__(self) -> None:
        if not self.scene_seeds or any(s < 0 for s in self.scene_seeds):
            raise ValueError(f"scene_seeds={list(self.scene_seeds)}: give seeds >= 0")


def random_rollouts(cfg: RolloutConfig, env_cfg: NavEnvConfig, seed: int) -> dict:
    """Collect random-policy frames with a TorchRL collector; returns frames and frames/s."""
    env = make_batched_env(NavEnv, cfg.pool, config=env_cfg, seed=seed)
    collector = Collector(
        env, policy=None, frames_per_batch=cfg.frames_per_batch, total_frames=cfg.frames
    )
    frames, start, collisions = 0, None, 0.0
    try:
        for batch in collector:
            if start is None:  # the first batch includes worker start-up and shader compilation
                start = time.perf_counter()
                continue
            frames += batch.numel()
            collisions += float(batch["next", "collision"].float().sum())
    finally:
        collector.shutdown()
    elapsed = time.perf_counter() - start if start is not None else float("nan")
    return {
        "frames": frames,
        "frames_per_s": frames / elapsed if frames else 0.0,
        "collision_rate": collisions / max(frames, 1),
        "workers": cfg.pool.workers,
    }


@register_job("quickstart", config=QuickstartConfig)
def run_quickstart(recipe: Recipe[QuickstartConfig], run: Run) -> dict:
    cfg = recipe.config
    summary: dict = {}
    for seed in cfg.scene_seeds:
        house = generate_house(seed)
        save_house(house, run.dir / "houses" / f"{scene_id(seed)}.json")
        for path in render_pictures(
            house,
            run.dir / "pictures" / scene_id(seed),
            cfg.picture_points,
            recipe.seed,
            cfg.env.sim,
        ):
            run.log_image(f"pictures/{scene_id(seed)}_{path.stem}", path, step=0)
    rollout = random_rollouts(cfg.rollouts, cfg.env, recipe.seed)
    run.log_scalars({f"rollouts/{k}": float(v) for k, v in rollout.items()}, step=0)
    summary.update({f"rollouts_{k}": v for k, v in rollout.items()})
    for i, stage in enumerate(cfg.stages):
        sub = load_recipe(stage.recipe, list(stage.overrides))
        with run.stage(f"{i}-{sub.name}") as stage_run:
            result = get_job(sub.job).run(sub, stage_run)
            stage_run.summary(result)
        summary.update({f"{sub.name}_{k}": v for k, v in result.items()})
        if sub.job == "vln_eval":
            print_success(result)
    return summary


def print_success(result: dict) -> None:
    """One line per evaluated (agent, map, split): its SR and SPL."""
    for key, sr in result.items():
        if key.endswith("/sr"):
            cell = key[: -len("/sr")]
            spl = 100 * result[f"{cell}/spl"]
            print(f"quickstart: {cell.replace('/', ' | ')}: SR {100 * sr:.1f}%, SPL {spl:.1f}%")
