"""Panorama encoder of C_high: circular ("panoramic") convolutions after appendix Table 4.

A 360 degree panorama has no left or right border, so every convolution and max pool pads the
width circularly (the last columns continue into the first) and the height with zeros (-inf for
pools). Padding is "same" (k - 1 in total), so a stage with stride s maps n columns to ceil(n / s).

Inputs are channels-last float panoramas [..., H, W, 4]: RGB / 255 and depth / depth_scale, the
layout of ``("plan", "pano")``; `panorama_input` builds one from an RGB-D observation.

Example:
    >>> cfg = ControllerConfig.preset("cpu")
    >>> enc = PanoramaEncoder(cfg)
    >>> enc(panorama_input(rgb, depth, cfg.depth_scale)).shape  # rgb [B, 64, 192, 3]
    torch.Size([B, 256])
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from topovln.modules.controller.config import ControllerConfig

IN_CHANNELS = 4  # R, G, B, depth


def panorama_input(rgb: torch.Tensor, depth: torch.Tensor, depth_scale: float) -> torch.Tensor:
    """uint8 RGB [..., H, W, 3] and depth in metres [..., H, W, 1] -> float [..., H, W, 4]."""
    if rgb.shape[-1] != 3 or depth.shape[-1] != 1 or rgb.shape[:-1] != depth.shape[:-1]:
        raise ValueError(
            f"panorama_input: expected rgb [..., H, W, 3] and depth [..., H, W, 1], "
            f"got {tuple(rgb.shape)} and {tuple(depth.shape)}"
        )
    return torch.cat([rgb.float() / 255.0, depth.float() / depth_scale], dim=-1)


def circular_pad(x: torch.Tensor, kernel: int, value: float) -> torch.Tensor:
    """Pad [N, C, H, W] for a "same" window: width circularly, height with ``value``."""
    before, after = (kernel - 1) // 2, kernel - 1 - (kernel - 1) // 2
    x = F.pad(x, (before, after, 0, 0), mode="circular")
    return F.pad(x, (0, 0, before, after), value=value)


class PanoConv2d(nn.Conv2d):
    """Conv2d whose width wraps around (circular padding), height zero-padded."""

    def __init__(self, in_channels: int, out_channels: int, kernel: int, stride: int):
        super().__init__(in_channels, out_channels, kernel, stride=stride, padding=0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(circular_pad(x, self.kernel_size[0], 0.0))


class PanoMaxPool2d(nn.MaxPool2d):
    """MaxPool2d whose width wraps around; the height padding never wins the max."""

    def __init__(self, kernel: int, stride: int):
        super().__init__(kernel, stride=stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(circular_pad(x, self.kernel_size, -math.inf))


def feature_map_size(config: ControllerConfig) -> tuple[int, int]:
    """(rows, columns) of the last conv stage's output for the configured panorama size."""
    h, w = config.pano_height, config.pano_width
    for conv_stride, pool_stride in zip(config.conv_strides, config.pool_strides, strict=True):
        for s in (conv_stride, pool_stride):
            h, w = math.ceil(h / s), math.ceil(w / s)
    return h, w


class PanoramaEncoder(nn.Module):
    """[..., H, W, 4] panoramas -> [..., embed_dim] embeddings z (PConv, BN, ReLU, pool stages)."""

    def __init__(self, config: ControllerConfig):
        super().__init__()
        self.input_shape = (config.pano_height, config.pano_width, IN_CHANNELS)
        layers: list[nn.Module] = []
        channels = (IN_CHANNELS, *config.conv_channels)
        stages = zip(
            config.conv_kernels,
            config.conv_strides,
            config.pool_kernels,
            config.pool_strides,
            strict=True,
        )
        for i, (kernel, stride, pool_kernel, pool_stride) in enumerate(stages):
            layers += [
                PanoConv2d(channels[i], channels[i + 1], kernel, stride),
                nn.BatchNorm2d(channels[i + 1]),
                nn.ReLU(inplace=True),
                PanoMaxPool2d(pool_kernel, pool_stride),
            ]
        self.features = nn.Sequential(*layers)
        h, w = feature_map_size(config)
        self.fc = nn.Linear(channels[-1] * h * w, config.embed_dim)

    def forward(self, pano: torch.Tensor) -> torch.Tensor:
        if tuple(pano.shape[-3:]) != self.input_shape:
            raise ValueError(
                "PanoramaEncoder: expected panoramas "
                f"[..., {', '.join(map(str, self.input_shape))}] (ControllerConfig pano_height, "
                f"pano_width, RGB-D), got {tuple(pano.shape)}"
            )
        lead = pano.shape[:-3]
        x = pano.reshape(-1, *self.input_shape).permute(0, 3, 1, 2)
        z = self.fc(self.features(x).flatten(1))
        return z.reshape(*lead, -1)
