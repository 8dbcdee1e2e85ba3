"""Batched environments from a recipe: one house per worker, in ``ParallelEnv`` or ``SerialEnv``.

TorchRL starts workers with the ``spawn`` method, so constructors must be picklable: a
``functools.partial`` of a module-level class, as built here.

Example:
    >>> env = make_batched_env(NavEnv, EnvPoolConfig(scene_seeds=[0, 1], workers=2))
    >>> env.rollout(5).shape
    torch.Size([2, 5])
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from torchrl.envs import EnvBase, ParallelEnv, SerialEnv


@dataclass(frozen=True)
class EnvPoolConfig:
    """How environments are batched."""

    scene_seeds: tuple[int, ...] = (0, 1)
    """Houses, assigned to workers round-robin."""
    workers: int = 2
    """Number of environments in the batch."""
    backend: Literal["parallel", "serial"] = "parallel"
    """"parallel": one process per env (ParallelEnv); "serial": all in this process."""

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ValueError(f"EnvPoolConfig.workers={self.workers!r}: must be >= 1")
        if not self.scene_seeds:
            raise ValueError("EnvPoolConfig.scene_seeds: give at least one house seed")
        if any(s < 0 for s in self.scene_seeds):
            raise ValueError(f"EnvPoolConfig.scene_seeds={list(self.scene_seeds)}: seeds are >= 0")


def make_batched_env(
    env_cls: Callable[..., EnvBase], pool: EnvPoolConfig, **env_kwargs: Any
) -> EnvBase:
    """``pool.workers`` instances of ``env_cls(scene_seed=..., **env_kwargs)``, batched."""
    makers = [
        functools.partial(
            env_cls, scene_seed=pool.scene_seeds[i % len(pool.scene_seeds)], **env_kwargs
        )
        for i in range(pool.workers)
    ]
    batched = ParallelEnv if pool.backend == "parallel" else SerialEnv
    return batched(pool.workers, makers)
