"""What DAgger collects with: the collection policy, the worker envs and the TorchRL collector.

The collection policy is the controller policy (Algorithm 1), then ``DaggerMixing`` (the expert's
action with probability beta), then ``ExpertLocalisation``: while enabled (the offline stage,
beta = 1), the subgoal index k follows the privileged ``("expert", "k")`` instead of C_high's own
localisation, so the offline data is the pure expert's (actions and subgoal switching). From the
first DAgger iteration on it is off and the learner's k decides which subgoal is labelled. beta
and the flag are registered buffers, shipped to the workers with the weights. While both hand
everything to the expert, C_high is not evaluated at all (``IdleWhileExpertActs``): its outputs
are unused then, and its forward passes were the largest part of an offline-stage worker's time.

Collector workers are spawned processes or Ray actors (``DaggerConfig.collector``), so
everything they build comes from module-level functions given through ``functools.partial``.

Example:
    >>> policy, mixing, localisation = build_collection_policy(ccfg, c_high, seed=0)
    >>> collector = make_collector(config, policy, seeds=[1, 2])
    >>> mixing.set_beta(0.75); localisation.set_enabled(False)
    >>> send_weights(collector, policy)
"""

from __future__ import annotations

import functools
from dataclasses import replace
from typing import TYPE_CHECKING

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import BaseCollector
from torchrl.envs import EnvBase, ParallelEnv, SerialEnv

from topovln import keys
from topovln.collectors import open_collector
from topovln.envs import EnvPoolConfig, make_batched_env
from topovln.envs.plan_follow import EXPERT_K, TASKS, PlanFollowConfig, PlanFollowEnv
from topovln.modules.controller import ControllerConfig, HighLevelController
from topovln.policies import DaggerMixing, build_controller_policy, dagger_policy
from topovln.world.geometry import N_SECTORS

if TYPE_CHECKING:
    from topovln.train.controller import DaggerConfig


class ExpertLocalisation(nn.Module):
    """``forward(k, expert_k) -> k``: the expert's k while enabled, the controller's otherwise."""

    enabled: torch.Tensor

    def __init__(self, enabled: bool = True):
        super().__init__()
        self.register_buffer("enabled", torch.zeros((), dtype=torch.bool))
        self.set_enabled(enabled)

    def set_enabled(self, enabled: bool) -> None:
        self.enabled.fill_(bool(enabled))

    def forward(self, k: torch.Tensor, expert_k: torch.Tensor) -> torch.Tensor:
        if k.shape != expert_k.shape:
            raise ValueError(
                f"ExpertLocalisation: {keys.PLAN_K} {tuple(k.shape)} and {EXPERT_K} "
                f"{tuple(expert_k.shape)} must have the same shape"
            )
        return torch.where(self.enabled, expert_k, k)


class IdleWhileExpertActs(nn.Module):
    """C_high for the collection policy, not evaluated while the expert alone acts (beta 1 and
    the expert's localisation: the offline stage). It then returns zero logits and distances,
    which neither the action (the expert's), k (the expert's) nor the samples (expert labels)
    read."""

    def __init__(self, c_high: nn.Module, mixing: DaggerMixing, localisation: ExpertLocalisation):
        super().__init__()
        self.c_high = c_high
        self._switches = (mixing, localisation)  # a tuple: read here, owned by the policy

    def expert_only(self) -> bool:
        mixing, localisation = self._switches
        return bool(mixing.beta >= 1.0) and bool(localisation.enabled)

    def forward(
        self, o_prev: torch.Tensor, o_curr: torch.Tensor, o_k: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        if self.expert_only():
            n = o_curr.shape[0]
            return o_curr.new_zeros(n, N_SECTORS), o_curr.new_zeros(n, 1)
        return self.c_high(o_prev, o_curr, o_k)


def build_collection_policy(
    config: ControllerConfig, c_high: nn.Module, seed: int
) -> tuple[TensorDictSequential, DaggerMixing, ExpertLocalisation]:
    """The collection policy over ``c_high`` (beta 1, expert localisation on) and its two
    switches."""
    mixing, localisation = DaggerMixing(1.0, seed=seed), ExpertLocalisation(True)
    learner = IdleWhileExpertActs(c_high, mixing, localisation)
    policy = TensorDictSequential(
        dagger_policy(build_controller_policy(config, learner), mixing),
        TensorDictModule(localisation, in_keys=[keys.PLAN_K, EXPERT_K], out_keys=[keys.PLAN_K]),
    )
    return policy, mixing, localisation


def collection_policy(config: ControllerConfig, seed: int) -> TensorDictSequential:
    """A worker's collection policy: its own C_high copy (eval mode: batch norm uses running
    statistics) and DAgger seed; weights, beta and the flag arrive by weight sync."""
    return build_collection_policy(config, HighLevelController(config).eval(), seed)[0]


def worker_env(scenes: tuple[int, ...], config: PlanFollowConfig, seed: int) -> EnvBase:
    """One worker's envs: a SerialEnv with one ``PlanFollowEnv`` per house, seeded."""
    env = make_batched_env(
        PlanFollowEnv,
        EnvPoolConfig(scene_seeds=scenes, workers=len(scenes), backend="serial"),
        config=config,
    )
    env.set_seed(seed)
    return env


def worker_scenes(config: DaggerConfig, worker: int) -> tuple[int, ...]:
    """Houses of ``worker``'s envs: env j gets ``train_scenes[(worker + W * j) % len]``."""
    w, scenes = max(config.workers, 1), config.train_scenes
    return tuple(scenes[(worker + w * j) % len(scenes)] for j in range(config.envs_per_worker))


def make_collector(
    config: DaggerConfig, policy: TensorDictSequential, seeds: list[int]
) -> BaseCollector:
    """``config.workers`` collector workers on ``config.collector``'s backend (worker w seeds
    its envs and DAgger draws with ``seeds[w]``), or with 0 workers a Collector in this process
    running ``policy`` itself. Batches are [workers, envs_per_worker, T] (or
    [envs_per_worker, T]); ``send_weights(collector, policy)`` ships the weights."""
    n = max(config.workers, 1)
    if len(seeds) != n:
        raise ValueError(f"make_collector: {len(seeds)} seeds for {n} workers")
    envs = [
        functools.partial(worker_env, worker_scenes(config, w), config.env, seeds[w])
        for w in range(n)
    ]
    factories = [functools.partial(collection_policy, config.controller, s) for s in seeds]
    return open_collector(
        config.collector,
        envs,
        policy,
        factories,
        config.frames_per_batch,
        in_process=config.workers == 0,
    )


def task_envs(
    config: PlanFollowConfig,
    scenes: tuple[int, ...],
    backend: str = "serial",
    labels: bool = False,
) -> SerialEnv | ParallelEnv:
    """Evaluation envs: one per (house, task kind), in that order, expert labels off unless
    ``labels``; all in this process ("serial") or one process each ("parallel")."""
    if backend not in ("serial", "parallel"):
        raise ValueError(f"task_envs: backend={backend!r}: expected 'serial' or 'parallel'")
    makers = []
    for scene in scenes:
        for kind in range(len(TASKS)):
            probs = tuple(float(i == kind) for i in range(len(TASKS)))
            cfg = replace(config, task_probs=probs, labels=labels)
            makers.append(functools.partial(PlanFollowEnv, scene_seed=scene, config=cfg))
    return (ParallelEnv if backend == "parallel" else SerialEnv)(len(makers), makers)
