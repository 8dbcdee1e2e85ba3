"""Training C_high with DAgger: the controller's part of the one DAgger loop (train/dagger.py).

The collector runs the controller policy (Algorithm 1; each env step takes the expert's action
with probability beta) in ``PlanFollowEnv`` houses; every visited state is expert-labelled (see
``topovln.train.samples``: C_high's (o_prev, o_curr, o_k, phi*, rho*) triples). Training is
0.5 CE(phi) + 0.5 MSE(rho) with rotation augmentation (``ControllerLoss``); the per-iteration
evaluation is success on fixed plan-following tasks in ``eval_scenes``. Schedule, buffer,
checkpoints and resuming are :func:`topovln.train.dagger.run_dagger`'s.

Example:
    >>> cfg = DaggerConfig.preset("cpu")
    >>> result = train_controller(cfg, Path("runs/dagger"), seed=0)
    >>> result.history[-1]["eval_success"]
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import ReplayBuffer

from topovln.collectors import CollectorBackend, check_workers, send_weights
from topovln.envs import NavEnvConfig
from topovln.envs.plan_follow import TASKS, PlanFollowConfig
from topovln.errors import require_at_least
from topovln.modules.controller import ControllerConfig, ControllerLoss, HighLevelController
from topovln.policies import build_controller_policy, env_rig
from topovln.sim import PanoramaConfig, SimConfig
from topovln.train.checkpoint import CONTROLLER, PANORAMAS, save_controller
from topovln.train.collection import build_collection_policy, make_collector, task_envs
from topovln.train.dagger import DaggerSchedule, DaggerTask, TrainResult, run_dagger
from topovln.train.panoramas import PanoramaTable
from topovln.train.rollouts import EpisodeResult, run_episodes
from topovln.train.samples import frames_to_samples, make_buffer, sample_inputs
from topovln.world.geometry import N_SECTORS


@dataclass(frozen=True)
class DaggerConfig(DaggerSchedule):
    """Everything a DAgger run of the controller needs; ``DaggerConfig.preset("cpu"|"paper")``.
    The schedule fields (``DaggerSchedule``) count C_high samples: the cpu preset collects ~24k
    offline samples and 6k per iteration (paper: 2M and 100k), its buffer holds 48k (about
    15 kB a sample at 32 x 96 panoramas, plus the plan panoramas stored once each: see
    ``topovln.train.panoramas``)."""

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
    """Collector workers (processes or Ray actors, see ``collector``); 0 collects in this
    process (Collector)."""
    envs_per_worker: int = 3
    """Environments per collector worker (a SerialEnv); houses are dealt round-robin."""
    frames_per_batch: int = 240
    """Frames per collector batch, over all workers."""
    eval_episodes: int = 3
    """Episodes per (house, task kind) of the per-iteration evaluation."""
    heldout_scenes: tuple[int, ...] = ()
    """Houses never trained on (say val_unseen's): every iteration records C_high's accuracy on
    ``heldout_samples`` expert samples collected once in them (``heldout_phi_accuracy``,
    ``heldout_phi_within1``, ``heldout_rho_abs_error``), whether it localises beyond the train
    houses. Empty: not measured."""
    heldout_samples: int = 2000
    """Expert samples of the held-out measure (drawn with the run's seed: every iteration, and a
    resumed run, scores the same ones)."""
    collector: CollectorBackend = field(default_factory=CollectorBackend)
    """Where the collector workers run: this machine's processes or a Ray cluster."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_workers(self)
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
        # The clearance C_low reads depth with the controller's rig, so it must be the env's.
        for name, (env_name, value) in env_rig(self.env.nav).items():
            if getattr(ctrl, name) != value:
                raise ValueError(
                    f"DaggerConfig: controller.{name}={getattr(ctrl, name)} differs from "
                    f"env.{env_name}={value} (set both)"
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
        require_at_least(self, 0, "workers")
        require_at_least(
            self, 1, "envs_per_worker", "frames_per_batch", "eval_episodes", "heldout_samples"
        )
        trained = sorted(set(self.heldout_scenes) & set(self.train_scenes))
        if trained:
            raise ValueError(
                f"DaggerConfig.heldout_scenes: houses {trained} are also train_scenes; held-out "
                "houses must be ones C_high never trains in"
            )
        if self.frames_per_batch % max(self.workers, 1):
            raise ValueError(
                f"DaggerConfig.frames_per_batch={self.frames_per_batch} must be divisible by "
                f"workers={self.workers}"
            )

    @classmethod
    def preset(cls, name: str) -> DaggerConfig:
        """ "cpu": 32 x 96 panoramas, six houses, ~24k offline samples and three DAgger
        iterations, sized for two CPU cores (< 45 min); the buffer holds every sample. "paper":
        the paper's C_high, 144 x 576 panoramas, 2M offline samples and 10 x 100k aggregated
        (about 0.42 MB a sample on disk besides the plan panoramas: size buffer_size to the
        disk); its 500k slots keep a uniform reservoir of the 3M (the offline expert data about
        two thirds of it)."""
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


class ControllerTask(DaggerTask):
    """C_high's collection, samples, loss and evaluation for :func:`run_dagger`."""

    model_file = CONTROLLER

    def __init__(self, config: DaggerConfig):
        self.config = self.schedule = config
        self._collector_parts: tuple | None = None
        self._evaluation = None
        self._heldout: TensorDictBase | None = None
        self.panoramas: PanoramaTable | None = None

    def make_buffer(self, path: Path) -> ReplayBuffer:
        """Samples under ``path``, their plan panoramas once each in ``path/panoramas``."""
        if (path / "storage" / "o_prev").is_dir():
            raise ValueError(
                f"{path}: its C_high samples hold their plan panoramas inline (the format of "
                f"topovln before the panorama table); this version cannot extend that buffer: "
                "start a new run (models exported from the old one still load)"
            )
        self.panoramas = PanoramaTable(path / PANORAMAS)
        config = self.config
        return make_buffer(
            path, config.buffer_size, config.batch_size, transform=self.panoramas.resolve
        )

    def storage_metrics(self, buffer: ReplayBuffer) -> dict[str, float]:
        """Bytes of a sample and of the plan panoramas (their table's rows), and both together
        per sample held."""
        sample = super().storage_metrics(buffer)["sample_bytes"]
        table = len(self.panoramas) * self.panoramas.row_bytes
        return {
            "sample_bytes": sample,
            "panorama_rows": len(self.panoramas),
            "panorama_bytes": table,
            "stored_bytes_per_sample": sample + table / max(len(buffer), 1),
        }

    def check_samples(self, samples: TensorDictBase) -> None:
        """The samples' panoramas must be the size this C_high reads."""
        cfg = self.config.controller
        size = tuple(samples["o_curr", "rgb"].shape[-3:-1])
        if size != (cfg.pano_height, cfg.pano_width):
            raise ValueError(
                f"buffer_from={self.config.buffer_from}: its samples' panoramas are "
                f"{size[0]} x {size[1]}, this controller reads {cfg.pano_height} x "
                f"{cfg.pano_width} (controller.pano_height / pano_width)"
            )

    def make_model(self) -> HighLevelController:
        return HighLevelController(self.config.controller)

    def make_loss(self, learner: nn.Module) -> nn.Module:
        return BufferLoss(ControllerLoss(learner, self.config.controller))

    def workers(self) -> int:
        return max(self.config.workers, 1)

    def open_collection(self, model: nn.Module, seeds: list[int]):
        policy, mixing, localisation = build_collection_policy(
            self.config.controller, model, seed=seeds[-1]
        )
        collector = make_collector(self.config, policy, seeds[:-1])
        self._collector_parts = (collector, policy, mixing, localisation)
        return collector

    def start_iteration(self, iteration: int, beta: float) -> None:
        collector, policy, mixing, localisation = self._collector_parts
        mixing.set_beta(beta)
        localisation.set_enabled(iteration == 0)  # the offline stage localises as the expert
        send_weights(collector, policy)

    def to_samples(self, batch: TensorDictBase, iteration: int) -> TensorDictBase:
        return frames_to_samples(batch, self.config.env.depth_scale, iteration, self.panoramas)

    def score(self, model: nn.Module, samples: TensorDictBase) -> dict[str, float]:
        """Accuracy of the current C_high on samples it has not been trained on yet."""
        return accuracy(model, self.panoramas.resolve(samples), "fresh")

    def evaluate(self, model: nn.Module, seed: int) -> dict[str, float]:
        """Success on fixed tasks (reseeded: the same tasks every iteration) and, with
        ``heldout_scenes``, the accuracy on the held-out houses' expert samples."""
        config = self.config
        if self._evaluation is None:
            self._evaluation = task_envs(config.env, config.eval_scenes)
        self._evaluation.set_seed(seed)
        policy = build_controller_policy(config.controller, model)
        out = _eval_metrics(run_episodes(self._evaluation, policy, config.eval_episodes))
        if config.heldout_scenes:
            if self._heldout is None:
                self._heldout = expert_samples(
                    config, config.heldout_scenes, config.heldout_samples, seed
                )
            out.update(accuracy(model, self._heldout, "heldout"))
        return out

    def export(self, model: nn.Module, path: Path) -> None:
        save_controller(path, self.config.controller, model)

    def close(self) -> None:
        if self._evaluation is not None and not self._evaluation.is_closed:
            self._evaluation.close()


class BufferLoss(nn.Module):
    """``ControllerLoss`` on a buffer batch (its augmentation ``generator`` exposed)."""

    def __init__(self, loss: ControllerLoss):
        super().__init__()
        self.loss = loss
        self.generator = loss.generator

    def forward(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        return self.loss(*sample_inputs(batch))


@torch.no_grad()
def accuracy(model: nn.Module, samples: TensorDictBase, name: str) -> dict[str, float]:
    """C_high's sector accuracy (exact and within one sector) and distance error on whole
    ``samples``, as ``{name}_phi_accuracy``, ``{name}_phi_within1``, ``{name}_rho_abs_error``."""
    o_prev, o_curr, o_k, phi, rho = sample_inputs(samples)
    logits, rho_pred = [], []
    for i in range(0, len(phi), 256):
        lg, r = model(o_prev[i : i + 256], o_curr[i : i + 256], o_k[i : i + 256])
        logits.append(lg)
        rho_pred.append(r.squeeze(-1))
    off = (torch.cat(logits).argmax(-1) - phi) % N_SECTORS
    return {
        f"{name}_phi_accuracy": float((off == 0).float().mean()),
        f"{name}_phi_within1": float(((off <= 1) | (off >= N_SECTORS - 1)).float().mean()),
        f"{name}_rho_abs_error": float((torch.cat(rho_pred) - rho).abs().mean()),
    }


def expert_samples(
    config: DaggerConfig, scenes: tuple[int, ...], n: int, seed: int
) -> TensorDictBase:
    """``n`` whole samples (plan panoramas included) of the expert following ``config.env``'s
    tasks in ``scenes``, one env a house in this process, seeded by ``seed``."""
    local = replace(
        config,
        train_scenes=scenes,
        heldout_scenes=(),
        workers=0,
        envs_per_worker=len(scenes),
        frames_per_batch=40 * len(scenes),
    )
    # beta 1 and the expert's localisation: the expert acts (C_high's outputs are unused).
    c_high = HighLevelController(config.controller).eval()
    policy, _, _ = build_collection_policy(config.controller, c_high, seed)
    collector = make_collector(local, policy, [seed])
    parts, have = [], 0
    with tempfile.TemporaryDirectory() as tmp:
        table = PanoramaTable(tmp)
        try:
            for batch in collector:
                part = table.resolve(frames_to_samples(batch, config.env.depth_scale, 0, table))
                parts.append(part)
                have += len(part)
                if have >= n:
                    break
        finally:
            collector.shutdown()
    return torch.cat(parts)[:n]


def train_controller(
    config: DaggerConfig,
    state_dir: Path,
    seed: int = 0,
    on_iteration: Callable[[dict[str, float], list[dict[str, float]]], None] | None = None,
) -> TrainResult:
    """Run (or resume, from ``state_dir/checkpoint.pt``) the controller's offline stage and
    DAgger iterations; ``on_iteration(record, history)`` is called after each checkpoint."""
    return run_dagger(ControllerTask(config), state_dir, seed, on_iteration)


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
