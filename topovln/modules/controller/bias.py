"""The "stubbornness" bias B of the paper: pull the waypoint direction towards the last one.

    phi'_i = softmax(phi)_i * N(dist(i, phi_prev); sigma^2)

with ``dist`` the circular distance in sectors (sectors 23 and 0 are neighbours). The result is
renormalised to a distribution (computed in log space, so a small sigma^2 cannot underflow to
0/0); that leaves its argmax, all that Algorithm 1 uses, unchanged. ``phi_prev = -1`` (no previous
step, phi'_0 = 1) and ``sigma2=None`` ("unbiased") give softmax(phi).

Example:
    >>> bias = StubbornnessBias(sigma2=3.0)
    >>> phi_biased = bias(phi_logits, phi_prev)  # [..., 24], [..., 1] int64 -> [..., 24]
"""

from __future__ import annotations

import torch
from torch import nn

from topovln.modules.controller.sectors import sector_distance
from topovln.world.geometry import N_SECTORS


class StubbornnessBias(nn.Module):
    """B(phi, phi_prev; sigma2) -> biased direction probabilities [..., 24]."""

    def __init__(self, sigma2: float | None):
        super().__init__()
        if sigma2 is not None and not sigma2 > 0:
            raise ValueError(f"StubbornnessBias: sigma2={sigma2!r} must be > 0 or None")
        self.sigma2 = sigma2

    def forward(self, phi_logits: torch.Tensor, phi_prev: torch.Tensor) -> torch.Tensor:
        if phi_logits.shape[-1] != N_SECTORS or phi_prev.shape != (*phi_logits.shape[:-1], 1):
            raise ValueError(
                f"StubbornnessBias: expected phi_logits [..., {N_SECTORS}] and phi_prev [..., 1], "
                f"got {tuple(phi_logits.shape)} and {tuple(phi_prev.shape)}"
            )
        log_p = torch.log_softmax(phi_logits.float(), dim=-1)
        if self.sigma2 is None:
            return log_p.exp()
        sectors = torch.arange(N_SECTORS, device=phi_logits.device)
        d = sector_distance(sectors, phi_prev.clamp(min=0)).float()
        log_gauss = torch.where(phi_prev >= 0, -(d**2) / (2.0 * self.sigma2), 0.0)
        return torch.softmax(log_p + log_gauss, dim=-1)
