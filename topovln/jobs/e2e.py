"""``job: e2e_dagger``: train an end-to-end agent (Seq2Seq or CMA) with VLN-CE's DAgger, on the
same collectors, buffer, checkpoints and resume code as the controller (train/dagger.py)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from topovln.jobs.dagger import DaggerJobOptions, run_dagger_job
from topovln.recipes import Recipe, register_job
from topovln.tracking import Run
from topovln.train.e2e import E2EDaggerConfig, E2ETask
from topovln.viz.controller import success_chart


@dataclass(frozen=True)
class E2EDaggerJob(E2EDaggerConfig, DaggerJobOptions):
    """A DAgger run of an end-to-end agent: the trainer's config, and where to resume from."""


@register_job("e2e_dagger", config=E2EDaggerJob)
def run_e2e_dagger(recipe: Recipe[E2EDaggerJob], run: Run) -> dict[str, Any]:
    cfg = recipe.config
    start = time.perf_counter()

    def on_iteration(record: dict[str, float], history: list[dict[str, float]]) -> None:
        step = int(record["iteration"])
        run.log_scalars({f"dagger/{k}": v for k, v in record.items()}, step=step)
        run.log_image("dagger/eval_success_per_iteration", success_chart(history, ()), step=step)

    task = E2ETask(cfg)
    result, state_dir = run_dagger_job(task, cfg, run, recipe.seed, on_iteration)
    history = result.history
    return {
        "agent": str(run.dir / task.model_file),
        "variant": cfg.agent.variant,
        "export": cfg.export,
        "state_dir": str(state_dir),
        "iterations": len(history),
        "frames_total": history[-1]["frames_total"],
        "buffer_len": result.buffer_len,
        "eval_success_per_iteration": [r["eval_success"] for r in history],
        "train_loss_per_iteration": [r["train_loss"] for r in history],
        "collect_fps_per_iteration": [r["collect_fps"] for r in history],
        "iteration_minutes": [(r["collect_s"] + r["train_s"] + r["eval_s"]) / 60 for r in history],
        "minutes": (time.perf_counter() - start) / 60,
    }
