"""What every DAgger job shares: resuming an interrupted run and exporting the trained model."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from topovln.distributed import is_main
from topovln.io import atomic_path
from topovln.tracking import Run
from topovln.train.checkpoint import CHECKPOINT
from topovln.train.dagger import DaggerTask, TrainResult, run_dagger


@dataclass(frozen=True)
class DaggerJobOptions:
    """Where a DAgger job resumes from and where its model goes."""

    resume: str | None = None
    """Run directory of an interrupted run to continue (its checkpoint and buffer live there and
    its schedule goes on); null starts afresh in this run's directory."""
    export: str | None = None
    """Where the trained model file is also copied (e.g. models/controller/cpu.pt or
    models/e2e/seq2seq.pt, which recipes/vln_eval.yaml reads); null copies it nowhere."""


def run_dagger_job(
    task: DaggerTask,
    options: DaggerJobOptions,
    run: Run,
    seed: int,
    on_iteration: Callable[[dict[str, float], list[dict[str, float]]], None],
) -> tuple[TrainResult, Path]:
    """Train ``task`` in ``run``'s directory (or resume ``options.resume``), copy the model
    into the run and to ``options.export``; returns the result and the state directory."""
    state_dir = Path(options.resume) if options.resume else run.dir
    if options.resume and not (state_dir / CHECKPOINT).exists():
        raise FileNotFoundError(f"resume: {state_dir / CHECKPOINT} does not exist")
    result = run_dagger(task, state_dir, seed, on_iteration)
    if not is_main():
        return result, state_dir  # under torchrun, rank 0 writes the files
    if state_dir != run.dir:
        shutil.copyfile(result.model_path, run.dir / task.model_file)
    if options.export:
        with atomic_path(options.export) as tmp:
            shutil.copyfile(result.model_path, tmp)
    return result, state_dir
