"""Training the end-to-end agents (Seq2Seq, CMA) with VLN-CE's DAgger: their part of the one
DAgger loop (train/dagger.py).

Collection: a TorchRL collector over ``VLNEnv`` workers on the training split (random episodes,
``labels`` on: the shortest-path follower's action towards the goal is the expert, as in
VLN-CE), each wrapped in ``TransformedEnv(env, e2e_state_primer(...))`` so the GRU state and
previous action are carried and reset. The collection policy is the agent's, then DAgger's
mixing (the expert's action with probability beta = 0.75^i), then the action taken is kept as
the previous action.

Samples are whole episodes: :class:`EpisodeAssembler` stitches each env's frames across
collector batches and emits an episode when it ends (STOP or ``max_steps``), stored compactly
and padded to ``max_steps``: the egocentric view as uint8 RGB and float16 depth (already divided
by the depth scale), the expert's action, the action taken before each step, the instruction
tokens. Training runs the agent over whole episodes from a zero state (inflection-weighted
cross-entropy, ``E2ELoss``); the per-iteration evaluation is the success rate (STOP within the
goal radius) on the first ``eval_episodes`` episodes of ``eval_split`` (val_seen, never
val_unseen).

Example:
    >>> cfg = E2EDaggerConfig.preset("cpu")
    >>> result = train_e2e(cfg, Path("runs/e2e"), seed=0)
    >>> result.history[-1]["eval_success"]
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn
from torchrl.envs import EnvBase, ParallelEnv, SerialEnv, TransformedEnv

from topovln import keys
from topovln.collectors import CollectorBackend, check_workers, open_collector, send_weights
from topovln.data.config import DatasetConfig
from topovln.data.files import load_vocab
from topovln.envs import NavEnvConfig
from topovln.envs.rollout import call_workers, rollout_episodes
from topovln.envs.vln import VLNEnv, VLNEnvConfig, episodes_of_worker
from topovln.errors import require_at_least
from topovln.modules.e2e import E2EConfig, E2ELoss, build_e2e_model, egocentric_view, save_e2e
from topovln.policies import DaggerMixing
from topovln.policies.e2e import build_e2e_policy, e2e_state_primer
from topovln.sim import PanoramaConfig, SimConfig
from topovln.train.dagger import DaggerSchedule, DaggerTask, TrainResult, run_dagger
from topovln.train.dataset import open_dataset
from topovln.train.samples import TRAJ_IDS


@dataclass(frozen=True)
class E2EDaggerConfig(DaggerSchedule):
    """A DAgger run of an end-to-end agent; ``E2EDaggerConfig.preset("cpu" | "paper")``. The
    schedule fields (``DaggerSchedule``) count episodes: ``offline_samples`` episodes with
    beta = 1, then ``samples_per_iteration`` per iteration; ``batch_size`` episodes a step."""

    agent: E2EConfig = field(default_factory=lambda: E2EConfig.preset("cpu"))
    """The agent (variant and sizes); its vocab_size is set from the dataset when 0."""
    dataset: str = "data/topovln-cpu"
    """Dataset folder (episode files, houses, card, vocabulary)."""
    maps_cache: str = "cache/maps"
    """The dataset's map store (``VLNEnv`` loads the maps; the agent reads none)."""
    train_split: str = "train"
    """Split whose episodes are collected (at random)."""
    eval_split: str = "val_seen"
    """Split of the per-iteration evaluation (model selection: never val_unseen)."""
    map_kind: Literal["ag", "predefined"] = "ag"
    """Which node paths select the episodes (VLNEnv keeps those with one); the agent uses no
    map."""
    max_steps: int = 150
    """Actions before a training episode is truncated (the stored episodes' length)."""
    eval_max_steps: int = 500
    """Actions before an evaluation episode is truncated (VLN-CE: 500)."""
    workers: int = 2
    """Collector workers (processes or Ray actors, see ``collector``); 0 collects in this
    process (Collector)."""
    envs_per_worker: int = 1
    """VLNEnvs per collector worker (a SerialEnv)."""
    frames_per_batch: int = 200
    """Frames per collector batch, over all workers."""
    eval_episodes: int = 12
    """Episodes of ``eval_split`` evaluated after each iteration (0: all)."""
    eval_workers: int = 2
    """VLNEnv processes of the per-iteration evaluation; 0 evaluates in this process."""
    collector: CollectorBackend = field(default_factory=CollectorBackend)
    """Where the collector workers run: this machine's processes or a Ray cluster."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_workers(self)
        require_at_least(self, 0, "workers", "eval_episodes", "eval_workers")
        require_at_least(
            self,
            1,
            "envs_per_worker",
            "frames_per_batch",
            "max_steps",
            "eval_max_steps",
        )
        if self.frames_per_batch % max(self.workers, 1):
            raise ValueError(
                f"E2EDaggerConfig.frames_per_batch={self.frames_per_batch} must be divisible by "
                f"workers={self.workers}"
            )
        if self.train_split == self.eval_split or "val_unseen" == self.eval_split:
            raise ValueError(
                f"E2EDaggerConfig: eval_split={self.eval_split!r} must differ from train_split="
                f"{self.train_split!r} and not be val_unseen (model selection on val_seen)"
            )

    @classmethod
    def preset(cls, name: str) -> E2EDaggerConfig:
        """Seq2Seq (set ``agent.variant`` for CMA). "cpu": the cpu dataset, 32 x 96 panoramas
        (a 32 x 24 view), 200 expert episodes and 2 iterations of 100, sized for two CPU cores
        (about 15 min). "paper": VLN-CE's schedule, 10
        iterations of 5000 episodes (the first with beta = 1), 4 epochs each, batch 5, lr
        2.5e-4, at the paper's panorama size (about 52 MB an episode of 500 steps on disk:
        size buffer_size to the disk; beyond it the reservoir keeps a share of every
        iteration)."""
        if name == "cpu":
            return cls(
                agent=E2EConfig.preset("cpu"),
                offline_samples=200,
                iterations=2,
                samples_per_iteration=100,
                offline_epochs=6,
                epochs=3,
                batch_size=8,
                lr=1e-3,
                buffer_size=4_000,
                fresh_samples=24,
            )
        if name == "paper":
            return cls(
                agent=E2EConfig.preset("paper"),
                dataset="data/topovln-r2r",
                offline_samples=5_000,
                iterations=9,
                samples_per_iteration=5_000,
                offline_epochs=4,
                epochs=4,
                batch_size=5,
                lr=2.5e-4,
                buffer_size=2_000,
                max_steps=500,
                workers=8,
                envs_per_worker=4,
                frames_per_batch=2048,
                eval_episodes=0,
                eval_workers=8,
                fresh_samples=100,
                torch_threads=8,
            )
        raise ValueError(f"E2EDaggerConfig preset {name!r}: expected 'cpu' or 'paper'")

    def env(self, split: str, sampling: str, max_steps: int, labels: bool) -> VLNEnvConfig:
        """The ``VLNEnv`` of ``split`` at the agent's panorama size (sliding on, as VLN-CE)."""
        pano = PanoramaConfig(height=self.agent.pano_height, width=self.agent.pano_width)
        return VLNEnvConfig(
            nav=NavEnvConfig(sim=SimConfig(pano=pano, sliding=True), max_steps=max_steps),
            dataset=self.dataset,
            maps_cache=self.maps_cache,
            split=split,
            map_kind=self.map_kind,
            sampling=sampling,
            labels=labels,
        )


def with_vocabulary(config: E2EDaggerConfig, words: int) -> E2EDaggerConfig:
    """``config`` with the agent's vocab_size set to the dataset's ``words`` (an error if it
    differs)."""
    have = config.agent.vocab_size
    if have and have != words:
        raise ValueError(
            f"E2EDaggerConfig.agent.vocab_size={have} but {config.dataset} has {words} words"
        )
    return replace(config, agent=replace(config.agent, vocab_size=words))


class EpisodeAssembler:
    """Stitches collector frames [..., T] (time last) into whole episodes, per env stream, and
    returns the episodes that ended, compact and padded to ``length`` steps."""

    def __init__(self, length: int, depth_scale: float):
        self.length, self.depth_scale = length, depth_scale
        # (env stream, trajectory id) -> (instruction tokens, episode id, compact pieces)
        self.partial: dict[tuple[int, int], tuple[torch.Tensor, torch.Tensor, list]] = {}

    def __call__(self, frames: TensorDictBase, iteration: int) -> TensorDict:
        streams = frames.reshape(-1, frames.shape[-1])
        done_episodes = []
        for s in range(streams.shape[0]):
            stream = streams[s]
            traj = stream.get(TRAJ_IDS)
            cuts = [0, *((traj[1:] != traj[:-1]).nonzero().flatten() + 1).tolist(), len(traj)]
            for a, b in zip(cuts[:-1], cuts[1:], strict=True):
                piece = stream[a:b]
                key = (s, int(traj[a]))
                if key not in self.partial:
                    first = piece[0]
                    self.partial[key] = (
                        first.get(keys.INSTR_TOKENS).clone(),
                        first.get(keys.EPISODE_ID).reshape(()).long(),
                        [],
                    )
                self.partial[key][2].append(self._compact(piece))
                if bool(piece[-1].get(("next", keys.DONE)).any()):
                    done_episodes.append(self._finish(*self.partial.pop(key), iteration))
        if not done_episodes:
            return TensorDict({}, batch_size=[0])
        return torch.stack(done_episodes)

    def _compact(self, piece: TensorDictBase) -> TensorDict:
        view = egocentric_view(
            piece.get(keys.OBS_RGB),
            piece.get(keys.OBS_DEPTH),
            piece.get(keys.OBS_HEADING),
            self.depth_scale,
        )
        return TensorDict(
            rgb=(view[..., :3] * 255.0).round().to(torch.uint8),
            depth=view[..., 3:].to(torch.float16),
            expert=piece.get(keys.EXPERT_ACTION).reshape(-1).long(),
            action=piece.get(keys.ACTION).reshape(-1).long(),
            batch_size=[len(piece)],
        )

    def _finish(
        self, tokens: torch.Tensor, episode_id: torch.Tensor, pieces: list, iteration: int
    ) -> TensorDict:
        steps = torch.cat(pieces)
        # The action taken before each step: the frames' own ("e2e", "prev_action") was
        # overwritten by the policy with the action of that very step.
        taken = steps.get("action")
        steps.set("prev_action", torch.cat([taken.new_full((1,), -1), taken[:-1]]))
        n = min(len(steps), self.length)
        padded = steps[:1].expand(self.length).clone().zero_()
        padded[:n] = steps[:n]
        padded.get("expert")[n:] = -1
        return TensorDict(
            view=padded.select("rgb", "depth"),  # [T, H, W, 3] uint8, [T, H, W, 1] float16
            expert=padded.get("expert"),
            prev_action=padded.get("prev_action"),
            mask=torch.arange(self.length) < n,
            tokens=tokens,
            episode_id=episode_id,
            length=torch.tensor(n),
            iteration=torch.tensor(iteration),
            batch_size=[],
        )


def episode_inputs(batch: TensorDictBase) -> tuple[torch.Tensor, ...]:
    """(view [B, T, H, W, 4], tokens, prev_action, expert, mask) of a batch of stored episodes,
    trimmed to its longest episode."""
    t = int(batch.get("length").max())
    view = torch.cat(
        [
            batch.get(("view", "rgb"))[:, :t].float() / 255.0,
            batch.get(("view", "depth"))[:, :t].float(),
        ],
        dim=-1,
    )
    return (
        view,
        batch.get("tokens"),
        batch.get("prev_action")[:, :t],
        batch.get("expert")[:, :t],
        batch.get("mask")[:, :t],
    )


class EpisodeLoss(nn.Module):
    """``E2ELoss`` on a buffer batch of episodes."""

    def __init__(self, loss: E2ELoss):
        super().__init__()
        self.loss = loss

    def forward(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        return self.loss(*episode_inputs(batch))


def collection_env(config: E2EDaggerConfig, dataset: DatasetConfig, seed: int) -> EnvBase:
    """One collector worker's envs: ``envs_per_worker`` VLNEnvs on the training split (random
    episodes, expert labels), carrying the agent's state."""
    env_cfg = config.env(config.train_split, "train", config.max_steps, labels=True)
    makers = [
        functools.partial(VLNEnv, env_cfg, dataset, seed=seed + i)
        for i in range(config.envs_per_worker)
    ]
    env = TransformedEnv(SerialEnv(len(makers), makers), e2e_state_primer(config.agent))
    env.set_seed(seed)
    return env


def collection_policy(config: E2EConfig, seed: int) -> nn.Module:
    """A worker's collection policy: its own agent copy and DAgger draws; weights and beta
    arrive by weight sync."""
    return build_e2e_policy(config, build_e2e_model(config).eval(), DaggerMixing(1.0, seed=seed))


class E2ETask(DaggerTask):
    """An end-to-end agent's collection, episodes, loss and evaluation for :func:`run_dagger`."""

    model_file = "agent.pt"

    def __init__(self, config: E2EDaggerConfig):
        vocab = load_vocab(config.dataset)
        self.config = self.schedule = with_vocabulary(config, len(vocab.words))
        self.dataset = open_dataset(config.dataset, config.maps_cache).config
        self.vocab_digest = vocab.digest
        self.assembler = EpisodeAssembler(config.max_steps, config.agent.depth_scale)
        self._parts: tuple | None = None
        self._evaluation: TransformedEnv | None = None

    def make_model(self) -> nn.Module:
        return build_e2e_model(self.config.agent)

    def make_loss(self, learner: nn.Module) -> nn.Module:
        return EpisodeLoss(E2ELoss(learner, self.config.agent))

    def workers(self) -> int:
        return max(self.config.workers, 1)

    def open_collection(self, model: nn.Module, seeds: list[int]):
        cfg = self.config
        mixing = DaggerMixing(1.0, seed=seeds[-1])
        policy = build_e2e_policy(cfg.agent, model, mixing)
        envs = [functools.partial(collection_env, cfg, self.dataset, s) for s in seeds[:-1]]
        collector = open_collector(
            cfg.collector,
            envs,
            policy,
            [functools.partial(collection_policy, cfg.agent, s) for s in seeds[:-1]],
            cfg.frames_per_batch,
            in_process=cfg.workers == 0,
        )
        self._parts = (collector, policy, mixing)
        return collector

    def start_iteration(self, iteration: int, beta: float) -> None:
        collector, policy, mixing = self._parts
        mixing.set_beta(beta)
        send_weights(collector, policy)

    def to_samples(self, batch: TensorDictBase, iteration: int) -> TensorDictBase:
        return self.assembler(batch, iteration)

    @torch.no_grad()
    def score(self, model: nn.Module, samples: TensorDictBase) -> dict[str, float]:
        """Teacher-forced accuracy of the current agent on episodes it was not trained on."""
        out = E2ELoss(model, self.config.agent)(*episode_inputs(samples))
        return {"fresh_action_accuracy": float(out["accuracy"]), "fresh_loss": float(out["loss"])}

    def evaluate(self, model: nn.Module, seed: int) -> dict[str, float]:
        """Success on the first ``eval_episodes`` episodes of ``eval_split`` (the same every
        iteration: the workers' eval shares restart)."""
        cfg = self.config
        if self._evaluation is None:
            env_cfg = cfg.env(cfg.eval_split, "eval", cfg.eval_max_steps, labels=False)
            workers = max(cfg.eval_workers, 1)
            makers = [
                functools.partial(VLNEnv, env_cfg, self.dataset, worker=w, workers=workers)
                for w in range(workers)
            ]
            batched = ParallelEnv if cfg.eval_workers else SerialEnv
            self._evaluation = TransformedEnv(batched(workers, makers), e2e_state_primer(cfg.agent))
            self._evaluation.base_env.start()
        env = self._evaluation
        workers = env.batch_size[0]
        n = call_workers(env.base_env, "num_episodes")[0]
        n = min(n, cfg.eval_episodes) if cfg.eval_episodes else n
        call_workers(env.base_env, "restart_episodes")
        shares = [episodes_of_worker(n, w, workers) for w in range(workers)]
        runs = rollout_episodes(env, build_e2e_policy(cfg.agent, model), shares)
        return {
            "eval_success": float(np.mean([r.success for r in runs])),
            "eval_stopped": float(np.mean([r.stopped for r in runs])),
            "eval_steps": float(np.mean([len(r.positions) - 1 for r in runs])),
            "eval_episodes": float(len(runs)),
        }

    def export(self, model: nn.Module, path: Path) -> None:
        save_e2e(path, self.config.agent, model, {"vocab_digest": self.vocab_digest})

    def close(self) -> None:
        if self._evaluation is not None and not self._evaluation.is_closed:
            self._evaluation.close()


def train_e2e(
    config: E2EDaggerConfig,
    state_dir: Path,
    seed: int = 0,
    on_iteration: Callable[[dict[str, float], list[dict[str, float]]], None] | None = None,
) -> TrainResult:
    """Run (or resume, from ``state_dir/checkpoint.pt``) an end-to-end agent's DAgger;
    ``on_iteration(record, history)`` is called after each checkpoint."""
    return run_dagger(E2ETask(config), state_dir, seed, on_iteration)
