"""The pretrained node encoder: circular CNN, global average pool, embedding, two label heads.

Convolutions and pools wrap around in width (the controller's PanoConv2d / PanoMaxPool2d), so a
whole-column roll of the panorama only rolls the feature maps and the pooled embedding barely
changes: the labels (room type, visible objects) do not depend on where a column points.

Example:
    >>> net = PanoramaFeatureNet(FeatureConfig.preset("cpu"), n_rooms=9, n_objects=25).eval()
    >>> net.embed(torch.rand(2, 64, 192, 4)).shape
    torch.Size([2, 128])
"""

from __future__ import annotations

import torch
from torch import nn

from topovln.modules.controller.encoder import IN_CHANNELS, PanoConv2d, PanoMaxPool2d
from topovln.modules.features.config import FeatureConfig


class PanoramaFeatureNet(nn.Module):
    """[..., H, W, 4] panoramas (RGB / 255, depth / depth_scale) -> [..., feat_dim] embeddings,
    plus room logits [..., n_rooms] and object logits [..., n_objects] for pretraining."""

    def __init__(self, config: FeatureConfig, n_rooms: int, n_objects: int) -> None:
        super().__init__()
        if n_rooms < 2 or n_objects < 1:
            raise ValueError(
                f"PanoramaFeatureNet: n_rooms={n_rooms} (>= 2), n_objects={n_objects} (>= 1)"
            )
        layers: list[nn.Module] = []
        channels = (IN_CHANNELS, *config.conv_channels)
        for i, (kernel, stride) in enumerate(
            zip(config.conv_kernels, config.conv_strides, strict=True)
        ):
            layers += [
                PanoConv2d(channels[i], channels[i + 1], kernel, stride),
                nn.BatchNorm2d(channels[i + 1]),
                nn.ReLU(inplace=True),
                PanoMaxPool2d(2, 2),
            ]
        self.trunk = nn.Sequential(*layers)
        self.embedding = nn.Sequential(nn.Linear(channels[-1], config.feat_dim), nn.ReLU())
        self.room_head = nn.Linear(config.feat_dim, n_rooms)
        self.object_head = nn.Linear(config.feat_dim, n_objects)

    def embed(self, pano: torch.Tensor) -> torch.Tensor:
        """Node features [..., feat_dim] of channels-last panoramas [..., H, W, 4]."""
        if pano.dim() < 3 or pano.shape[-1] != IN_CHANNELS:
            raise ValueError(
                f"PanoramaFeatureNet: expected panoramas [..., H, W, {IN_CHANNELS}], "
                f"got {tuple(pano.shape)}"
            )
        lead = pano.shape[:-3]
        x = pano.reshape(-1, *pano.shape[-3:]).permute(0, 3, 1, 2)
        z = self.embedding(self.trunk(x).mean((2, 3)))
        return z.reshape(*lead, -1)

    def forward(self, pano: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(embedding, room logits, object logits)."""
        z = self.embed(pano)
        return z, self.room_head(z), self.object_head(z)
