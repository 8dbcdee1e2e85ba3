"""One online DAgger loop for every learner: the controller's C_high and the end-to-end agents.

Iteration ``i`` (0 = the offline stage):

1. ``beta_i = beta_decay ** i`` (1 at iteration 0: pure expert) and the current weights go to the
   collector workers (``DaggerTask.start_iteration``).
2. The TorchRL collector runs the task's collection policy (each env step takes the expert's
   action with probability beta); the task turns the frames into labelled samples
   (``DaggerTask.to_samples``: C_high's (o_prev, o_curr, o_k, phi*, rho*) triples, or whole
   episodes for a recurrent agent) and exactly ``offline_samples`` (i = 0) or
   ``samples_per_iteration`` of them are aggregated into the replay buffer on disk. The buffer
   holds at most ``buffer_size`` samples; once full, reservoir sampling keeps it a uniform sample
   of everything aggregated so far (``topovln.train.samples.aggregate``), so every iteration,
   the offline expert data included, keeps its share.
3. ``offline_epochs`` (i = 0) or ``epochs`` epochs of AdamW on the whole aggregated buffer
   (``DaggerTask.loss``), at ``lr`` throughout or decayed linearly over each phase
   (``lr_schedule``).
4. The task's evaluation (``DaggerTask.evaluate``), then a checkpoint.

A collector worker that dies (a Ray actor killed, its node lost) stops the run with one line
(``CollectorWorkerLost``) after writing the buffer's metadata, so the samples of the unfinished
iteration stay on disk and a resumed run keeps them.

Under ``torchrun --nproc_per_node N`` (topovln.distributed) rank 0 alone collects, holds the
buffer, evaluates and writes the checkpoints; training is data-parallel: for every step rank 0
samples the batch of ``batch_size`` from the buffer and broadcasts it, each rank trains on every
N-th sample of it (DistributedDataParallel; BatchNorm statistics synchronised over the ranks),
so a step's gradient is that of the whole batch, as in one process. Augmentation draws differ per
rank. The other ranks wait for rank 0 while it collects and evaluates.

With ``buffer_from`` the offline stage collects nothing: the buffer of an earlier run is copied
in and a fresh learner trains on it (one learner against another on the same samples).

Resuming (same ``state_dir``) restarts at the iteration after the last checkpoint with the model,
optimiser, RNG states and the buffer as they were then. The reservoir's draws are seeded per
(run seed, iteration), so the resumed iteration writes the slots the killed one wrote, with the
same samples where collection repeats them; samples it had written elsewhere are valid labelled
data and stay.

Example:
    >>> task = ControllerTask(DaggerConfig.preset("cpu"))
    >>> result = run_dagger(task, Path("runs/dagger"), seed=0)
    >>> result.history[-1]["eval_success"]
"""

from __future__ import annotations

import copy
import logging
import os
import shutil
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import ReplayBuffer

from topovln import distributed
from topovln.collectors import CollectorWorkerLost, next_batch
from topovln.devices import check_device, make_deterministic, resolve_device
from topovln.errors import require_at_least
from topovln.train.checkpoint import BUFFER, CHECKPOINT, load_checkpoint, save_checkpoint
from topovln.train.samples import aggregate, make_buffer

log = logging.getLogger(__name__)
LR_SCHEDULES = ("constant", "linear")
RESERVOIR_STREAM = 17  # the reservoir's draws: seeded by (run seed, iteration, this)


@dataclass(frozen=True)
class DaggerSchedule:
    """The DAgger schedule and optimisation, shared by every learner's config."""

    offline_samples: int = 24_000
    """Samples collected with beta = 1 in iteration 0."""
    iterations: int = 4
    """DAgger iterations after the offline stage."""
    samples_per_iteration: int = 6_000
    """Samples aggregated by each DAgger iteration."""
    beta_decay: float = 0.75
    """p of beta_i = p ** i."""
    offline_epochs: int = 4
    """Epochs over the buffer after the offline stage."""
    epochs: int = 1
    """Epochs over the aggregated buffer after each DAgger iteration (E)."""
    batch_size: int = 64
    """Training batch size (samples)."""
    lr: float = 1e-3
    """AdamW learning rate."""
    lr_schedule: str = "constant"
    """The learning rate within each training phase (the offline epochs, each iteration's
    epochs): "constant" (``lr`` throughout) or "linear" (``lr`` decayed linearly towards 0 over
    the phase's steps, back at ``lr`` for the next phase, so every iteration's model, the
    evaluated and exported one, ends annealed)."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    buffer_size: int = 48_000
    """Most samples kept on disk; beyond it, reservoir sampling keeps a uniform share of every
    iteration."""
    fresh_samples: int = 1024
    """Newly collected samples scored before training on them (generalisation to new states)."""
    torch_threads: int = 1
    """Torch threads of the training process (collector workers use one each)."""
    device: str = "auto"
    """Where the learner trains: "auto" (CUDA when available), "cpu", "cuda", ... Collection and
    evaluation run a CPU copy, refreshed after each iteration's training."""
    buffer_from: str | None = None
    """Run directory of an earlier DAgger run of the same task: its buffer (every sample it
    aggregated, as of its last finished iteration) is copied into this run, whose offline stage
    then collects nothing and trains a fresh learner for ``offline_epochs`` on those samples.
    Compares learners (a wider C_high, another loss) on data already paid for; the samples keep
    their iteration numbers, so ``iterations`` must be 0. null: collect as usual."""

    def __post_init__(self) -> None:
        name = type(self).__name__
        require_at_least(self, 0, "iterations", "epochs", "fresh_samples")
        require_at_least(
            self,
            1,
            "offline_samples",
            "samples_per_iteration",
            "offline_epochs",
            "batch_size",
            "buffer_size",
            "torch_threads",
        )
        check_device(self)
        if not 0 < self.beta_decay <= 1:
            raise ValueError(f"{name}.beta_decay={self.beta_decay!r}: must be in (0, 1]")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(
                f"{name}.lr_schedule={self.lr_schedule!r}: expected one of {list(LR_SCHEDULES)}"
            )
        if not self.lr > 0 or self.weight_decay < 0:
            raise ValueError(
                f"{name}: lr={self.lr!r} must be > 0 and weight_decay={self.weight_decay!r} >= 0"
            )
        if self.batch_size > min(self.offline_samples, self.buffer_size):
            raise ValueError(
                f"{name}.batch_size={self.batch_size} exceeds offline_samples or buffer_size"
            )
        if self.buffer_from is not None and (not self.buffer_from or self.iterations):
            raise ValueError(
                f"{name}.buffer_from={self.buffer_from!r}: expected a run directory, with "
                f"iterations=0 (got {self.iterations}): the copied samples keep the source "
                "run's iteration numbers, which new iterations would reuse"
            )

    def beta(self, iteration: int) -> float:
        """beta_i = p ** i: the probability that a collection step takes the expert's action."""
        return self.beta_decay**iteration

    def samples(self, iteration: int) -> int:
        """Samples aggregated by ``iteration``."""
        return self.offline_samples if iteration == 0 else self.samples_per_iteration


class DaggerTask(ABC):
    """What one learner brings to :func:`run_dagger`; the loop owns everything else (buffer,
    optimiser, schedule, checkpoints, resuming)."""

    schedule: DaggerSchedule

    @abstractmethod
    def make_model(self) -> nn.Module:
        """A fresh learner (on the CPU)."""

    @abstractmethod
    def make_loss(self, learner: nn.Module) -> nn.Module:
        """``loss(batch) -> {"loss": ..., metric: ...}`` on a buffer batch; a loss with a
        ``generator`` (augmentation draws) has its state checkpointed."""

    @abstractmethod
    def open_collection(self, model: nn.Module, seeds: list[int]) -> Any:
        """The TorchRL collector over ``model`` (workers seeded by ``seeds``: one per worker and
        one for the DAgger draws)."""

    @abstractmethod
    def workers(self) -> int:
        """Collector workers (seeds: one each and one more for the DAgger draws)."""

    @abstractmethod
    def start_iteration(self, iteration: int, beta: float) -> None:
        """Set beta (and any other switch) and send the weights to the collector workers."""

    @abstractmethod
    def to_samples(self, batch: TensorDictBase, iteration: int) -> TensorDictBase:
        """Labelled samples (with an int64 ``iteration`` entry) from a collector batch."""

    @abstractmethod
    def score(self, model: nn.Module, samples: TensorDictBase) -> dict[str, float]:
        """Metrics of the current model on samples it was not trained on yet."""

    @abstractmethod
    def evaluate(self, model: nn.Module, seed: int) -> dict[str, float]:
        """The per-iteration evaluation (fixed episodes, seeded by ``seed``)."""

    @abstractmethod
    def export(self, model: nn.Module, path: Path) -> None:
        """Write what evaluation loads (the model file) to ``path``."""

    model_file: str = "model.pt"
    """Name of the exported model file in the state directory."""

    def make_buffer(self, path: Path) -> ReplayBuffer:
        """The on-disk replay buffer under ``path`` (samples stored as ``to_samples`` gives
        them; a task whose samples refer to data stored beside them overrides this)."""
        return make_buffer(path, self.schedule.buffer_size, self.schedule.batch_size)

    def storage_metrics(self, buffer: ReplayBuffer) -> dict[str, float]:
        """What the buffer's samples take on disk (records of every iteration)."""
        return {"sample_bytes": int(buffer.storage[:1].bytes())}

    def check_samples(self, samples: TensorDictBase) -> None:  # noqa: B027 (optional check)
        """Raise a ValueError naming what does not fit where ``samples`` (from another run's
        buffer, ``buffer_from``) cannot train this task's model."""

    def close(self) -> None:  # noqa: B027 (optional hook: most tasks hold nothing more)
        """Release what the task opened besides the collector (evaluation envs)."""


@dataclass
class TrainResult:
    """What a run produced: per-iteration records, the model file and the buffer size."""

    history: list[dict[str, float]]
    model_path: Path
    buffer_len: int

    @property
    def controller_path(self) -> Path:
        """The model file (the name the controller's callers use)."""
        return self.model_path


def run_dagger(
    task: DaggerTask,
    state_dir: Path,
    seed: int = 0,
    on_iteration: Callable[[dict[str, float], list[dict[str, float]]], None] | None = None,
) -> TrainResult:
    """Run (or resume, from ``state_dir/checkpoint.pt``) the offline stage and the DAgger
    iterations of ``task``; ``on_iteration(record, history)`` is called after each checkpoint."""
    config = task.schedule
    world, main = distributed.world_size(), distributed.is_main()
    if config.batch_size % world:
        raise ValueError(
            f"{type(config).__name__}.batch_size={config.batch_size}: {world} ranks need a "
            f"multiple of {world} (equal shares of every batch)"
        )
    state_dir = Path(state_dir)
    state_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.torch_threads)
    model = task.make_model()  # what collects and is evaluated (CPU)
    device = resolve_device(config.device)
    make_deterministic(device)
    # Collector workers get `model`: under torchrun the learner (with synchronised BatchNorm,
    # which holds a process group) is a copy.
    alone = device.type == "cpu" and world == 1
    learner = model if alone else copy.deepcopy(model).to(device)
    learner = distributed.sync_batchnorm(learner, device)
    loss_fn = task.make_loss(learner)
    generator = getattr(loss_fn, "generator", None)
    if distributed.rank():  # augmentation and dropout draws of their own on ranks > 0
        if generator is not None:
            generator.manual_seed(distributed.rank_seed(generator.initial_seed()))
        torch.manual_seed(distributed.rank_seed(torch.initial_seed()))
    optimiser = torch.optim.AdamW(
        learner.parameters(), lr=config.lr, weight_decay=config.weight_decay
    )
    history: list[dict[str, float]] = []
    start, frames_total, offered = 0, 0, 0
    model_path = state_dir / task.model_file

    state = load_checkpoint(state_dir)
    seeded = config.buffer_from is not None  # trains on another run's samples, collects none
    if seeded and main and state is None:
        offered = copy_buffer(Path(config.buffer_from), state_dir, config.buffer_size)
    buffer = task.make_buffer(state_dir / BUFFER) if main else None
    if state is not None:
        model.load_state_dict(state["model"])
        learner.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimizer"])
        single = {"loss_rng": state.get("loss_rng"), "torch_rng": state["torch_rng"]}
        rngs = distributed.own(state.get("rng_ranks"), single)
        if rngs is not None:  # None: a rank the checkpoint did not run, starting afresh
            if generator is not None and rngs["loss_rng"] is not None:
                generator.set_state(rngs["loss_rng"])
            torch.set_rng_state(rngs["torch_rng"])
        start, frames_total, history = state["iteration"], state["frames"], state["history"]
        offered = state.get("offered", state["buffer_len"])
    if buffer is not None and (state is not None or seeded):
        buffer.loads(state_dir / BUFFER)
        if state is None:  # a fresh run on the samples copied from buffer_from
            task.check_samples(buffer.storage[:1])
            log.info("%s: %d samples from %s", state_dir, len(buffer), config.buffer_from)
        else:
            if len(buffer) != state["buffer_len"]:
                # Killed between the buffer's metadata and the checkpoint: the samples are
                # valid labelled data, so they are kept (this iteration aggregates again).
                log.warning(
                    "%s: the buffer holds %d samples, the checkpoint %d; keeping them all",
                    state_dir,
                    len(buffer),
                    state["buffer_len"],
                )
            log.info("resuming %s at iteration %d (%d samples)", state_dir, start, len(buffer))
    if start > config.iterations:
        return TrainResult(history, model_path, len(buffer) if buffer is not None else 0)

    # Seeds of the envs and of the DAgger draws, per (run seed, first iteration, worker).
    seeds = np.random.SeedSequence([seed, start]).generate_state(task.workers() + 1)
    model.eval()  # batch norm and dropout off whenever the policy acts
    collecting = main and not seeded
    collector = task.open_collection(model, [int(s) for s in seeds]) if collecting else None
    net = distributed.data_parallel(loss_fn, device)
    try:
        batches = iter(collector) if collector is not None else None
        for iteration in range(start, config.iterations + 1):
            epochs = config.offline_epochs if iteration == 0 else config.epochs
            if not main:  # train on rank 0's batches; it collects, evaluates and saves
                train_epochs(learner, net, optimiser, None, epochs, config)
                distributed.gather(_rng_states(generator))
                continue
            record: dict[str, float] = {"iteration": iteration, "beta": config.beta(iteration)}
            if collecting:
                task.start_iteration(iteration, config.beta(iteration))

            # Collect exactly `target` labelled samples with the current policy.
            target = config.samples(iteration) if collecting else 0
            added, frames, fresh = 0, 0, []
            reservoir = np.random.default_rng([seed, iteration, RESERVOIR_STREAM])
            t0 = time.perf_counter()
            while added < target:
                batch = _next_batch(batches, buffer, state_dir, iteration)
                frames += batch.numel()
                new = task.to_samples(batch, iteration)[: target - added]
                if not len(new):
                    continue
                offered = aggregate(buffer, new, config.buffer_size, offered, reservoir)
                if sum(len(f) for f in fresh) < config.fresh_samples:
                    fresh.append(new[: config.fresh_samples].clone())
                added += len(new)
            collect_s = time.perf_counter() - t0
            frames_total += frames
            record.update(
                frames=frames,
                frames_total=frames_total,
                samples=added,
                offered=offered,
                buffer_len=len(buffer),
                **task.storage_metrics(buffer),
                collect_s=collect_s,
                collect_fps=frames / collect_s if frames else 0.0,
                **buffer_shares(buffer, iteration),
            )
            if fresh:
                record.update(task.score(model, torch.cat(fresh)[: config.fresh_samples]))

            # Train on the whole aggregated buffer.
            t0 = time.perf_counter()
            record.update(train_epochs(learner, net, optimiser, buffer, epochs, config))
            if learner is not model:
                model.load_state_dict(learner.state_dict())
            record.update(train_s=time.perf_counter() - t0)

            t0 = time.perf_counter()
            model.eval()
            record.update(task.evaluate(model, seed + 1_000_003))
            record["eval_s"] = time.perf_counter() - t0

            history.append(record)
            task.export(model, model_path)
            ranks = distributed.gather(_rng_states(generator))
            save_checkpoint(
                state_dir,
                {
                    **({"rng_ranks": ranks} if world > 1 else {}),
                    "iteration": iteration + 1,
                    "frames": frames_total,
                    "history": history,
                    "model": model.state_dict(),
                    "optimizer": optimiser.state_dict(),
                    "loss_rng": generator.get_state() if generator is not None else None,
                    "torch_rng": torch.get_rng_state(),
                    "buffer_len": len(buffer),
                    "offered": offered,
                },
                buffer,
            )
            log.info(
                "iteration %d: %s", iteration, " ".join(f"{k}={v:.4g}" for k, v in record.items())
            )
            if on_iteration is not None:
                on_iteration(record, history)
    finally:
        if collector is not None:
            collector.shutdown()
        task.close()
    history, buffer_len = distributed.broadcast((history, len(buffer) if main else 0))
    return TrainResult(history, model_path, buffer_len)


def copy_buffer(source: Path, state_dir: Path, max_size: int) -> int:
    """Copy the buffer of the DAgger run in ``source`` into ``state_dir`` (whole, then renamed
    into place: a copy killed half-way leaves nothing; one already there is kept); returns how
    many samples the source had been offered (the reservoir's count)."""
    state = load_checkpoint(source)
    if state is None or not (source / BUFFER).is_dir():
        raise FileNotFoundError(
            f"buffer_from: {source / CHECKPOINT} or {source / BUFFER} does not exist (expected "
            "the directory of a DAgger run with a finished iteration)"
        )
    if state["buffer_len"] > max_size:
        raise ValueError(
            f"buffer_from: {source} holds {state['buffer_len']} samples, more than "
            f"buffer_size={max_size}"
        )
    target = state_dir / BUFFER
    if not target.exists():
        tmp = state_dir / f".{BUFFER}.{os.getpid()}"
        try:
            shutil.copytree(source / BUFFER, tmp)
            os.replace(tmp, target)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return int(state.get("offered", state["buffer_len"]))


def _rng_states(generator: torch.Generator | None) -> dict[str, torch.Tensor | None]:
    """This rank's random states, saved per rank under torchrun."""
    loss_rng = generator.get_state() if generator is not None else None
    return {"loss_rng": loss_rng, "torch_rng": torch.get_rng_state()}


def _next_batch(batches, buffer: ReplayBuffer, state_dir: Path, iteration: int):
    """The collector's next batch. When a worker died, the samples this iteration aggregated
    are kept on disk (the buffer's metadata written: resuming keeps them, see ``run_dagger``)
    and the run stops with one line saying so."""
    try:
        return next_batch(batches)
    except CollectorWorkerLost as e:
        buffer.dumps(state_dir / BUFFER)
        then = (
            f"to continue, run again with resume: {state_dir}"
            if (state_dir / CHECKPOINT).exists()
            else "no iteration had finished, so a new run starts over"
        )
        raise CollectorWorkerLost(
            f"{state_dir}: iteration {iteration} stopped: {e}; the {len(buffer)} samples "
            f"collected so far are saved in {state_dir / BUFFER}; {then}"
        ) from e


def buffer_shares(buffer: ReplayBuffer, last: int) -> dict[str, float]:
    """The share of the buffer's samples from each iteration 0..last."""
    its = buffer.storage[: len(buffer)].get("iteration")
    counts = torch.bincount(its.reshape(-1), minlength=last + 1)
    return {f"buffer_share_it{i}": float(c) / len(buffer) for i, c in enumerate(counts.tolist())}


def train_epochs(
    learner: nn.Module,
    loss_fn: nn.Module,
    optimiser: torch.optim.Optimizer,
    buffer: ReplayBuffer | None,
    epochs: int,
    schedule: DaggerSchedule,
) -> dict[str, float]:
    """``epochs`` passes over the buffer at ``schedule``'s learning rate; mean losses and
    metrics, and samples/s. Under torchrun, rank 0 holds the buffer (the others pass None) and
    broadcasts each batch; every rank trains on its share and the metrics are averaged over the
    ranks."""
    learner.train()
    device = next(learner.parameters()).device
    steps = epochs * (len(buffer) // buffer.batch_size) if buffer is not None else 0
    steps = distributed.broadcast(steps)
    world = distributed.world_size()
    sums: dict[str, float] = {}
    samples, t0 = 0, time.perf_counter()
    for step in range(steps):
        # Set every step (a resumed optimiser's state carries the rate it last had).
        decay = 1.0 - step / steps if schedule.lr_schedule == "linear" else 1.0
        for group in optimiser.param_groups:
            group["lr"] = schedule.lr * decay
        batch = distributed.broadcast(buffer.sample() if buffer is not None else None)
        samples += len(batch)
        if world > 1:
            batch = batch[torch.from_numpy(distributed.shard(len(batch)))]
        out = loss_fn(batch.to(device))
        optimiser.zero_grad(set_to_none=True)
        out["loss"].backward()
        optimiser.step()
        values = [float(v.detach()) for v in out.values()]
        if world > 1:  # the means over the whole batch (equal shares)
            values = (distributed.all_sum(torch.tensor(values)) / world).tolist()
        for key, value in zip(out.keys(), values, strict=True):
            sums[key] = sums.get(key, 0.0) + value
    learner.eval()
    elapsed = time.perf_counter() - t0
    metrics = {f"train_{k}": v / max(steps, 1) for k, v in sums.items()}
    metrics["train_steps"] = steps
    metrics["train_samples_per_s"] = samples / max(elapsed, 1e-9)
    return metrics
