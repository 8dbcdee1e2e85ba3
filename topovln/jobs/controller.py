"""``job: controller_dagger`` (train C_high: offline stage + online DAgger) and
``job: controller_eval`` (the paper's Table 2 for a trained controller)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from typing import Any

from topovln.distributed import main_first
from topovln.envs.plan_follow import TASKS
from topovln.evaluate.controller import ControllerEvalConfig, evaluate_controller
from topovln.jobs.dagger import DaggerJobOptions, run_dagger_job
from topovln.recipes import Recipe, register_job
from topovln.tracking import Run, progress
from topovln.train.checkpoint import CONTROLLER
from topovln.train.controller import ControllerTask, DaggerConfig
from topovln.viz.controller import success_chart
from topovln.world import generate_house, scene_id


@dataclass(frozen=True)
class ControllerDaggerJob(DaggerConfig, DaggerJobOptions):
    """A DAgger run of the controller: the trainer's config, and where to resume from."""


@register_job("controller_dagger", config=ControllerDaggerJob, distributed=True)
def run_controller_dagger(recipe: Recipe[ControllerDaggerJob], run: Run) -> dict[str, Any]:
    cfg = recipe.config
    start = time.perf_counter()
    store = cfg.env.map_store()
    with main_first():  # under torchrun rank 0 builds the maps, the others read them
        houses = set(cfg.train_scenes) | set(cfg.eval_scenes) | set(cfg.heldout_scenes)
        for seed in progress(sorted(houses), desc="maps"):
            store.get(generate_house(seed), scene_id(seed), cfg.env.maps_seed)
    maps_s = time.perf_counter() - start

    def on_iteration(record: dict[str, float], history: list[dict[str, float]]) -> None:
        step = int(record["iteration"])
        run.log_scalars({f"dagger/{k}": v for k, v in record.items()}, step=step)
        run.log_image("dagger/success_per_iteration", success_chart(history, TASKS), step=step)

    result, state_dir = run_dagger_job(ControllerTask(cfg), cfg, run, recipe.seed, on_iteration)
    history = result.history
    last = history[-1]
    return {
        "controller": str(run.dir / CONTROLLER),
        "export": cfg.export,
        "state_dir": str(state_dir),
        "iterations": len(history),
        "frames_total": last["frames_total"],
        "buffer_len": result.buffer_len,
        "offline_eval_success": history[0]["eval_success"],
        "final_eval_success": last["eval_success"],
        "best_eval_success": max(r["eval_success"] for r in history),
        "final_fresh_phi_accuracy": last.get("fresh_phi_accuracy", float("nan")),
        "final_heldout_phi_accuracy": last.get("heldout_phi_accuracy", float("nan")),
        "maps_minutes": maps_s / 60,
        "minutes": (time.perf_counter() - start) / 60,
    }


@register_job("controller_eval", config=ControllerEvalConfig)
def run_controller_eval(recipe: Recipe[ControllerEvalConfig], run: Run) -> dict[str, Any]:
    cfg = recipe.config
    store = cfg.env.map_store()
    for seed in progress(sorted(set(cfg.seen_scenes) | set(cfg.unseen_scenes)), desc="maps"):
        store.get(generate_house(seed), scene_id(seed), cfg.env.maps_seed)
    rows = evaluate_controller(cfg, run.dir, recipe.seed)
    print((run.dir / "table.md").read_text())
    summary = {f"{r['setting']}/{r['map']}/{r['split']}": r["success"] for r in rows}
    sectors = run.dir / "sectors.json"
    if sectors.exists():
        for r in json.loads(sectors.read_text()):
            summary[f"sectors/{r['split']}/phi_accuracy"] = r["phi_accuracy"]
    return summary
