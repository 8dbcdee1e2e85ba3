"""C_high: the shared panorama encoder plus the direction classifier and distance regressor.

The classifier (appendix Table 5) reads (z_prev, z_prev - z_curr, z_curr, z_curr - z_k, z_k) and
scores the 24 waypoint sectors; the regressor (Table 6) reads (z_curr, z_curr - z_k, z_k) and
predicts the waypoint distance rho in metres.

Example:
    >>> c_high = HighLevelController(ControllerConfig.preset("cpu"))
    >>> phi_logits, rho = c_high(o_prev, o_curr, o_k)  # each [B, 64, 192, 4] -> [B, 24], [B, 1]
"""

from __future__ import annotations

import torch
from torch import nn

from topovln.modules.controller.config import ControllerConfig
from topovln.modules.controller.encoder import PanoramaEncoder
from topovln.world.geometry import N_SECTORS


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int) -> nn.Sequential:
    """Fully connected layers with ReLU between them (none after the last)."""
    dims = (in_dim, *hidden)
    layers: list[nn.Module] = []
    for a, b in zip(dims[:-1], dims[1:], strict=True):
        layers += [nn.Linear(a, b), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers, nn.Linear(dims[-1], out_dim))


class HighLevelController(nn.Module):
    """(o_prev, o_curr, o_k) panoramas [..., H, W, 4] -> (phi_logits [..., 24], rho [..., 1])."""

    def __init__(self, config: ControllerConfig):
        super().__init__()
        self.encoder = PanoramaEncoder(config)
        self.classifier = mlp(5 * config.embed_dim, config.classifier_hidden, N_SECTORS)
        self.regressor = mlp(3 * config.embed_dim, config.regressor_hidden, 1)

    def forward(
        self, o_prev: torch.Tensor, o_curr: torch.Tensor, o_k: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        if not o_prev.shape == o_curr.shape == o_k.shape:
            raise ValueError(
                "HighLevelController: o_prev, o_curr, o_k must share one shape, got "
                f"{tuple(o_prev.shape)}, {tuple(o_curr.shape)}, {tuple(o_k.shape)}"
            )
        # One encoder pass over all three so batch norm sees them together.
        z_prev, z_curr, z_k = self.encoder(torch.stack([o_prev, o_curr, o_k])).unbind(0)
        phi_logits = self.classifier(
            torch.cat([z_prev, z_prev - z_curr, z_curr, z_curr - z_k, z_k], dim=-1)
        )
        rho = self.regressor(torch.cat([z_curr, z_curr - z_k, z_k], dim=-1))
        return phi_logits, rho
