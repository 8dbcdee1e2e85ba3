"""DAgger mixing: per env, take the expert's action with probability beta.

beta is a registered buffer, so `collector.update_policy_weights_(policy)` ships a new value to the
collector's workers together with the weights. The draws come from the module's own seeded
torch Generator: the same seed and call sequence give the same choices.

Example:
    >>> mixing = DaggerMixing(beta=1.0, seed=cfg.seed)
    >>> policy = dagger_policy(build_controller_policy(cfg, c_high), mixing)
    >>> mixing.set_beta(0.75**iteration)
"""

from __future__ import annotations

import math

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn

from topovln.keys import ACTION, EXPERT_ACTION


class DaggerMixing(nn.Module):
    """``forward(action, expert_action) -> action``: expert's where a uniform draw < beta."""

    beta: torch.Tensor

    def __init__(self, beta: float = 1.0, seed: int = 0, action_shape: tuple[int, ...] = ()):
        super().__init__()
        if math.prod(action_shape) != 1:
            raise ValueError(
                f"DaggerMixing: action_shape={action_shape!r} must hold one action, e.g. () or (1,)"
            )
        self.register_buffer("beta", torch.zeros(()))
        self.set_beta(beta)
        self.action_shape = tuple(action_shape)
        self.generator = torch.Generator().manual_seed(seed)

    def set_beta(self, beta: float) -> None:
        """Set the probability of taking the expert action (0 = learner only, 1 = expert only)."""
        if not 0.0 <= beta <= 1.0:
            raise ValueError(f"DaggerMixing.set_beta: beta={beta!r} must be in [0, 1]")
        self.beta.fill_(beta)

    def forward(self, action: torch.Tensor, expert_action: torch.Tensor) -> torch.Tensor:
        if action.shape != expert_action.shape:
            raise ValueError(
                f"DaggerMixing: {ACTION} {tuple(action.shape)} and {EXPERT_ACTION} "
                f"{tuple(expert_action.shape)} must have the same shape"
            )
        envs = action.shape[: action.ndim - len(self.action_shape)]
        # Drawn on the CPU generator whatever the device, so runs match across devices.
        u = torch.rand(envs, generator=self.generator).to(self.beta.device)
        take = (u < self.beta).reshape(*envs, *([1] * len(self.action_shape)))
        return torch.where(take.to(action.device), expert_action, action)


def dagger_policy(policy: TensorDictModule, mixing: DaggerMixing) -> TensorDictSequential:
    """``policy`` followed by ``mixing`` of its ``"action"`` with ``("expert", "action")``."""
    return TensorDictSequential(
        policy, TensorDictModule(mixing, in_keys=[ACTION, EXPERT_ACTION], out_keys=[ACTION])
    )
