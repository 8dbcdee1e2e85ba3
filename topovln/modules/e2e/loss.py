"""The end-to-end agents' DAgger loss: inflection-weighted cross-entropy over whole episodes
(VLN-CE): steps where the expert's action differs from its previous one weigh
``inflection_weight``, the others 1, so the rare turns into a new direction are not drowned by
long runs of FORWARD."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from topovln.modules.e2e.config import E2EConfig


def inflection_weights(expert: torch.Tensor, coefficient: float) -> torch.Tensor:
    """Float [B, T]: ``coefficient`` where ``expert[:, t] != expert[:, t - 1]`` (and at t = 0),
    else 1."""
    changed = torch.ones_like(expert, dtype=torch.bool)
    changed[:, 1:] = expert[:, 1:] != expert[:, :-1]
    return torch.where(changed, coefficient, 1.0)


class E2ELoss(nn.Module):
    """``forward(model, view, tokens, prev_action, expert, mask) -> {"loss", "accuracy"}`` on a
    batch of episodes [B, T] (``mask`` the valid steps), from a zero state."""

    def __init__(self, model: nn.Module, config: E2EConfig):
        super().__init__()
        self.model = model
        self.config = config

    def forward(
        self,
        view: torch.Tensor,
        tokens: torch.Tensor,
        prev_action: torch.Tensor,
        expert: torch.Tensor,
        mask: torch.Tensor,
    ) -> dict[str, torch.Tensor]:
        b = view.shape[0]
        state = view.new_zeros(b, self.config.state_layers, self.config.hidden)
        logits, _ = self.model(view, tokens, prev_action, state)
        weights = inflection_weights(expert, self.config.inflection_weight) * mask
        ce = F.cross_entropy(logits.flatten(0, 1), expert.clamp(min=0).flatten(), reduction="none")
        loss = (ce * weights.flatten()).sum() / weights.sum().clamp(min=1e-6)
        correct = (logits.argmax(-1) == expert) & mask
        return {"loss": loss, "accuracy": correct.sum() / mask.sum().clamp(min=1)}
