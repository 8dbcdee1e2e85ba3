"""Training C_high with DAgger on TorchRL collectors: an explicit loop, one iteration at a time.

Iteration ``i`` (0 = the offline stage):

1. ``beta_i = beta_decay ** i`` (1 at iteration 0: pure expert) goes into the ``DaggerMixing``
   buffer and, with the current weights, to the collector workers
   (``collector.update_policy_weights_()``).
2. The collector runs the controller policy (Algorithm 1; each env step takes the expert's action
   with probability beta) in ``PlanFollowEnv`` houses; every visited state is expert-labelled
   (see ``topovln.train.samples``) and exactly ``offline_samples`` (i = 0) or
   ``samples_per_iteration`` samples are aggregated into the replay buffer on disk. The buffer
   holds at most ``buffer_size`` samples; once full, reservoir sampling keeps it a uniform
   sample of everything aggregated so far (``topovln.train.samples.aggregate``), so every
   iteration, the offline expert data included, keeps its share.
3. ``offline_epochs`` (i = 0) or ``epochs`` epochs of AdamW on the whole aggregated buffer
   (0.5 CE(phi) + 0.5 MSE(rho) with rotation augmentation, ``ControllerLoss``).
4. A short evaluation (success on fixed tasks in ``eval_scenes``), then a checkpoint.

Resuming (same ``state_dir``) restarts at the iteration after the last checkpoint with the model,
optimiser, RNG states and the buffer as they were then. The reservoir's draws are seeded per
(run seed, iteration), so the resumed iteration writes the slots the killed one wrote, with the
same samples where collection repeats them; samples it had written elsewhere are valid labelled
data and stay.

Example:
    >>> cfg = DaggerConfig.preset("cpu")
    >>> result = train_controller(cfg, Path("runs/dagger"), seed=0)
    >>> result.history[-1]["eval_success"]
"""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import ReplayBuffer

from topovln.envs import NavEnvConfig
from topovln.envs.plan_follow import TASKS, PlanFollowConfig
from topovln.modules.controller import ControllerConfig, ControllerLoss, HighLevelController
from topovln.policies import build_controller_policy
from topovln.sim import PanoramaConfig, SimConfig
from topovln.train.checkpoint import (
    BUFFER,
    CONTROLLER,
    load_checkpoint,
    save_checkpoint,
    save_controller,
)
from topovln.train.collection import build_collection_policy, make_collector, task_envs
from topovln.train.rollouts import EpisodeResult, run_episodes
from topovln.train.samples import aggregate, frames_to_samples, make_buffer, sample_inputs
from topovln.world.geometry import N_SECTORS

log = logging.getLogger(__name__)
RESERVOIR_STREAM = 17  # the reservoir's draws: seeded by (run seed, iteration, this)


@dataclass(frozen=True)
class DaggerConfig:
    """Everything a DAgger run of the controller needs; ``DaggerConfig.preset("cpu"|"paper")``."""

    controller: ControllerConfig = field(default_factory=lambda: ControllerConfig.preset("cpu"))
    """C_high architecture, loss weights, bias and localisation threshold."""
    env: PlanFollowConfig = field(default_factory=PlanFollowConfig)
    """Plan-following tasks (its panorama size must match the controller's)."""
    train_scenes: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    """Houses the data is collected in (the "seen" houses; as the dataset's train split). Every
    collector env keeps one house, so at most max(workers, 1) x envs_per_worker of them."""
    eval_scenes: tuple[int, ...] = (0, 1)
    """Houses of the per-iteration evaluation (one env per house and task kind)."""
    workers: int = 2
    """Collector processes (MultiSyncCollector); 0 collects in this process (Collector)."""
    envs_per_worker: int = 3
    """Environments per collector process (a SerialEnv); houses are dealt round-robin."""
    frames_per_batch: int = 240
    """Frames per collector batch, over all workers."""
    offline_samples: int = 24_000
    """Samples collected with beta = 1 in iteration 0 (paper: 2M)."""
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
    """Training batch size."""
    lr: float = 1e-3
    """AdamW learning rate."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    buffer_size: int = 48_000
    """Most samples kept on disk (about 46 kB each at 32 x 96 panoramas); beyond it, reservoir
    sampling keeps a uniform share of every iteration."""
    eval_episodes: int = 3
    """Episodes per (house, task kind) of the per-iteration evaluation."""
    fresh_samples: int = 1024
    """Newly collected samples scored before training on them (generalisation to new states)."""
    torch_threads: int = 1
    """Torch threads of the training process (collector workers use one each). On a shared
    2-core machine one thread trains ~10x faster than two (measured: 258 vs 27 samples/s)."""
    device: str = "cpu"
    """Where C_high trains ("cpu", "cuda", ...). Collection and evaluation run a CPU copy,
    refreshed after each iteration's training."""

    def __post_init__(self) -> None:
        ctrl, pano = self.controller, self.env.nav.sim.pano
        if (ctrl.pano_height, ctrl.pano_width) != (pano.height, pano.width):
            raise ValueError(
                f"DaggerConfig: controller panoramas {ctrl.pano_height}x{ctrl.pano_width} differ "
                f"from env.nav.sim.pano {pano.height}x{pano.width}"
            )
        if ctrl.depth_scale != self.env.depth_scale:
            raise ValueError(
                f"DaggerConfig: controller.depth_scale={ctrl.depth_scale} differs from "
                f"env.depth_scale={self.env.depth_scale}"
            )
        if not self.train_scenes or not self.eval_scenes:
            raise ValueError("DaggerConfig: train_scenes and eval_scenes must not be empty")
        envs = max(self.workers, 1) * self.envs_per_worker
        if len(set(self.train_scenes)) > envs:
            # Each collector env holds one house for the whole run (worker_scenes).
            raise ValueError(
                f"DaggerConfig.train_scenes: {len(set(self.train_scenes))} houses but "
                f"max(workers, 1) x envs_per_worker = {envs} collector envs, one house each: "
                f"{len(set(self.train_scenes)) - envs} houses would never be visited; raise "
                "workers or envs_per_worker, or list fewer houses"
            )
        for name in ("workers", "iterations", "epochs", "fresh_samples"):
            if getattr(self, name) < 0:
                raise ValueError(f"DaggerConfig.{name}={getattr(self, name)!r}: must be >= 0")
        for name in (
            "envs_per_worker",
            "frames_per_batch",
            "offline_samples",
            "samples_per_iteration",
            "offline_epochs",
            "batch_size",
            "buffer_size",
            "eval_episodes",
            "torch_threads",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"DaggerConfig.{name}={getattr(self, name)!r}: must be >= 1")
        if self.frames_per_batch % max(self.workers, 1):
            raise ValueError(
                f"DaggerConfig.frames_per_batch={self.frames_per_batch} must be divisible by "
                f"workers={self.workers}"
            )
        try:
            torch.device(self.device)
        except RuntimeError as e:
            raise ValueError(
                f"DaggerConfig.device={self.device!r}: expected a torch device such as 'cpu' or "
                "'cuda'"
            ) from e
        if not 0 < self.beta_decay <= 1:
            raise ValueError(f"DaggerConfig.beta_decay={self.beta_decay!r}: must be in (0, 1]")
        if not self.lr > 0 or self.weight_decay < 0:
            raise ValueError(
                f"DaggerConfig: lr={self.lr!r} must be > 0 and weight_decay="
                f"{self.weight_decay!r} >= 0"
            )
        if self.batch_size > min(self.offline_samples, self.buffer_size):
            raise ValueError(
                f"DaggerConfig.batch_size={self.batch_size} exceeds offline_samples or buffer_size"
            )

    @classmethod
    def preset(cls, name: str) -> DaggerConfig:
        """ "cpu": 32 x 96 panoramas, six houses, ~24k offline samples and three DAgger
        iterations, sized for two CPU cores (< 45 min); the buffer holds every sample. "paper":
        the paper's C_high, 144 x 576 panoramas, 2M offline samples and 10 x 100k aggregated
        (about 1.2 MB a sample on disk: size buffer_size to the disk); its 500k slots keep a
        uniform reservoir of the 3M (the offline expert data about two thirds of it)."""
        # A blocked FORWARD slides along the obstacle, as in VLN-CE (Habitat's allow_sliding).
        # Without it a blocked step leaves the observation unchanged, so a deterministic
        # controller repeats it until the step limit (measured: ~230 of 260 steps collisions).
        if name == "cpu":
            pano = PanoramaConfig.preset("cpu", height=32, width=96)
            return cls(
                controller=ControllerConfig.preset("cpu", pano_height=32, pano_width=96),
                env=PlanFollowConfig(
                    nav=NavEnvConfig(sim=SimConfig(pano=pano, sliding=True), max_steps=300),
                ),
            )
        if name == "paper":
            pano = PanoramaConfig.preset("paper")
            return cls(
                controller=ControllerConfig.preset("paper"),
                env=PlanFollowConfig(
                    nav=NavEnvConfig(sim=SimConfig(pano=pano, sliding=True)), map_pano=pano
                ),
                train_scenes=tuple(range(61)),
                eval_scenes=(0, 1, 2, 3),
                workers=8,
                envs_per_worker=8,
                frames_per_batch=1024,
                offline_samples=2_000_000,
                iterations=10,
                samples_per_iteration=100_000,
                offline_epochs=4,
                epochs=4,
                batch_size=128,
                buffer_size=500_000,
                eval_episodes=10,
                torch_threads=8,
            )
        raise ValueError(f"DaggerConfig preset {name!r}: expected 'cpu' or 'paper'")

    def beta(self, iteration: int) -> float:
        """beta_i = p ** i: the probability that a collection step takes the expert's action."""
        return self.beta_decay**iteration

    def samples(self, iteration: int) -> int:
        """Samples aggregated by ``iteration``."""
        return self.offline_samples if iteration == 0 else self.samples_per_iteration


@dataclass
class TrainResult:
    """What a run produced: per-iteration records, the controller file and the buffer size."""

    history: list[dict[str, float]]
    controller_path: Path
    buffer_len: int


def train_controller(
    config: DaggerConfig,
    state_dir: Path,
    seed: int = 0,
    on_iteration: Callable[[dict[str, float], list[dict[str, float]]], None] | None = None,
) -> TrainResult:
    """Run (or resume, from ``state_dir/checkpoint.pt``) the offline stage and the DAgger
    iterations; ``on_iteration(record, history)`` is called after each checkpoint."""
    state_dir = Path(state_dir)
    state_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.torch_threads)
    c_high = HighLevelController(config.controller)  # what collects and is evaluated (CPU)
    device = torch.device(config.device)
    learner = c_high if device.type == "cpu" else copy.deepcopy(c_high).to(device)
    loss_fn = ControllerLoss(learner, config.controller)
    optimiser = torch.optim.AdamW(
        learner.parameters(), lr=config.lr, weight_decay=config.weight_decay
    )
    buffer = make_buffer(state_dir / BUFFER, config.buffer_size, config.batch_size)
    history: list[dict[str, float]] = []
    start, frames_total, offered = 0, 0, 0

    state = load_checkpoint(state_dir)
    if state is not None:
        c_high.load_state_dict(state["model"])
        learner.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimizer"])
        loss_fn.generator.set_state(state["loss_rng"])
        torch.set_rng_state(state["torch_rng"])
        buffer.loads(state_dir / BUFFER)
        if len(buffer) != state["buffer_len"]:
            # Killed between the buffer's metadata and the checkpoint: the samples are valid
            # labelled data, so they are kept (this iteration aggregates its samples again).
            log.warning(
                "%s: the buffer holds %d samples, the checkpoint %d; keeping them all",
                state_dir,
                len(buffer),
                state["buffer_len"],
            )
        start, frames_total, history = state["iteration"], state["frames"], state["history"]
        offered = state.get("offered", state["buffer_len"])
        log.info("resuming %s at iteration %d (%d samples)", state_dir, start, len(buffer))
    if start > config.iterations:
        return TrainResult(history, state_dir / CONTROLLER, len(buffer))

    # Seeds of the envs and of the DAgger draws, per (run seed, first iteration, worker).
    seeds = np.random.SeedSequence([seed, start]).generate_state(max(config.workers, 1) + 1)
    c_high.eval()  # batch norm uses running statistics whenever the policy acts
    policy, mixing, localisation = build_collection_policy(
        config.controller, c_high, seed=int(seeds[-1])
    )
    collector = make_collector(config, policy, [int(s) for s in seeds[:-1]])
    evaluation = task_envs(config.env, config.eval_scenes)
    try:
        batches = iter(collector)
        for iteration in range(start, config.iterations + 1):
            record: dict[str, float] = {"iteration": iteration, "beta": config.beta(iteration)}
            mixing.set_beta(config.beta(iteration))
            localisation.set_enabled(iteration == 0)
            collector.update_policy_weights_()

            # Collect exactly `target` labelled samples with the current policy.
            target, added, frames, fresh = config.samples(iteration), 0, 0, []
            reservoir = np.random.default_rng([seed, iteration, RESERVOIR_STREAM])
            t0 = time.perf_counter()
            while added < target:
                batch = next(batches)
                samples = frames_to_samples(batch, config.env.depth_scale, iteration)
                samples = samples[: target - added]
                offered = aggregate(buffer, samples, config.buffer_size, offered, reservoir)
                if sum(len(f) for f in fresh) < config.fresh_samples:
                    fresh.append(samples[: config.fresh_samples].clone())
                added, frames = added + len(samples), frames + batch.numel()
            collect_s = time.perf_counter() - t0
            frames_total += frames
            record.update(
                frames=frames,
                frames_total=frames_total,
                samples=added,
                offered=offered,
                buffer_len=len(buffer),
                sample_bytes=_sample_bytes(samples),
                collect_s=collect_s,
                collect_fps=frames / collect_s,
                **_buffer_shares(buffer, iteration),
            )
            if fresh:
                record.update(_score(c_high, torch.cat(fresh)[: config.fresh_samples]))

            # Train on the whole aggregated buffer.
            epochs = config.offline_epochs if iteration == 0 else config.epochs
            t0 = time.perf_counter()
            record.update(_train_epochs(learner, loss_fn, optimiser, buffer, epochs))
            if learner is not c_high:
                c_high.load_state_dict(learner.state_dict())
            train_s = time.perf_counter() - t0
            record.update(train_s=train_s)

            # Evaluate on fixed tasks (reseeded: the same tasks every iteration).
            t0 = time.perf_counter()
            evaluation.set_seed(seed + 1_000_003)
            c_high.eval()
            record.update(
                _eval_metrics(
                    run_episodes(
                        evaluation,
                        build_controller_policy(config.controller, c_high),
                        config.eval_episodes,
                    )
                )
            )
            record["eval_s"] = time.perf_counter() - t0

            history.append(record)
            save_controller(state_dir / CONTROLLER, config.controller, c_high)
            save_checkpoint(
                state_dir,
                {
                    "iteration": iteration + 1,
                    "frames": frames_total,
                    "history": history,
                    "model": c_high.state_dict(),
                    "optimizer": optimiser.state_dict(),
                    "loss_rng": loss_fn.generator.get_state(),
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
        collector.shutdown()
        if not evaluation.is_closed:
            evaluation.close()
    return TrainResult(history, state_dir / CONTROLLER, len(buffer))


def _sample_bytes(samples: TensorDictBase) -> int:
    """Bytes one stored sample takes in the buffer."""
    return int(samples[:1].bytes())


def _buffer_shares(buffer: ReplayBuffer, last: int) -> dict[str, float]:
    """The share of the buffer's samples from each iteration 0..last."""
    its = buffer.storage[: len(buffer)].get("iteration")
    counts = torch.bincount(its.reshape(-1), minlength=last + 1)
    return {f"buffer_share_it{i}": float(c) / len(buffer) for i, c in enumerate(counts.tolist())}


def _train_epochs(
    c_high: HighLevelController,
    loss_fn: ControllerLoss,
    optimiser: torch.optim.Optimizer,
    buffer: ReplayBuffer,
    epochs: int,
) -> dict[str, float]:
    """``epochs`` passes over the buffer; mean losses and metrics, and samples/s."""
    c_high.train()
    device = next(c_high.parameters()).device
    steps = epochs * (len(buffer) // buffer.batch_size)
    sums: dict[str, float] = {}
    t0 = time.perf_counter()
    for _ in range(steps):
        out = loss_fn(*(t.to(device) for t in sample_inputs(buffer.sample())))
        optimiser.zero_grad(set_to_none=True)
        out["loss"].backward()
        optimiser.step()
        for key, value in out.items():
            sums[key] = sums.get(key, 0.0) + float(value.detach())
    c_high.eval()
    elapsed = time.perf_counter() - t0
    metrics = {f"train_{k}": v / max(steps, 1) for k, v in sums.items()}
    metrics["train_steps"] = steps
    metrics["train_samples_per_s"] = steps * buffer.batch_size / max(elapsed, 1e-9)
    return metrics


@torch.no_grad()
def _score(c_high: HighLevelController, samples: TensorDictBase) -> dict[str, float]:
    """Accuracy of the current C_high on samples it has not been trained on yet."""
    c_high.eval()
    o_prev, o_curr, o_k, phi, rho = sample_inputs(samples)
    logits, rho_pred = [], []
    for i in range(0, len(phi), 256):
        lg, r = c_high(o_prev[i : i + 256], o_curr[i : i + 256], o_k[i : i + 256])
        logits.append(lg)
        rho_pred.append(r.squeeze(-1))
    pred = torch.cat(logits).argmax(-1)
    off = (pred - phi) % N_SECTORS
    return {
        "fresh_phi_accuracy": float((off == 0).float().mean()),
        "fresh_phi_within1": float(((off <= 1) | (off >= N_SECTORS - 1)).float().mean()),
        "fresh_rho_abs_error": float((torch.cat(rho_pred) - rho).abs().mean()),
    }


def _eval_metrics(results: list[EpisodeResult]) -> dict[str, float]:
    """Means over the evaluation episodes, success also per task kind."""
    out: dict[str, float] = {}
    for name in (
        "success",
        "oscillations",
        "reversals",
        "premature_advances",
        "collisions",
        "steps",
        "distance_to_goal",
    ):
        out[f"eval_{name}"] = float(np.mean([r.metrics[name] for r in results]))
    out["eval_stopped"] = float(np.mean([r.stopped for r in results]))
    for kind, task in enumerate(TASKS):
        sel = [r.metrics["success"] for r in results if r.kind == kind]
        if sel:
            out[f"eval_success_{task}"] = float(np.mean(sel))
    return out
