"""The egocentric view: the 90-degree front of the fixed-orientation panorama by the heading.

Column ``c`` of a ``W``-wide panorama looks at world yaw ``-c * 2 pi / W`` (columns run
clockwise), so the agent facing yaw ``h`` looks at column ``-h * W / (2 pi)``; its view is the
``W / 4`` columns centred there, left to right (wrapping around the panorama's seam).

Example:
    >>> rgb = torch.zeros(2, 32, 96, 3, dtype=torch.uint8); depth = torch.ones(2, 32, 96, 1)
    >>> egocentric_view(rgb, depth, torch.zeros(2, 1), depth_scale=15.0).shape
    torch.Size([2, 32, 24, 4])
"""

from __future__ import annotations

import math

import torch


def egocentric_view(
    rgb: torch.Tensor, depth: torch.Tensor, heading: torch.Tensor, depth_scale: float
) -> torch.Tensor:
    """Float [..., H, W / 4, 4] (RGB / 255, depth / ``depth_scale``) from uint8 RGB
    [..., H, W, 3], depth [..., H, W, 1] (m) and heading [..., 1] (radians)."""
    if rgb.shape[:-1] != depth.shape[:-1] or rgb.shape[-1] != 3 or depth.shape[-1] != 1:
        raise ValueError(
            f"egocentric_view: expected RGB [..., H, W, 3] and depth [..., H, W, 1], got "
            f"{tuple(rgb.shape)} and {tuple(depth.shape)}"
        )
    lead, (h, w) = rgb.shape[:-3], rgb.shape[-3:-1]
    if heading.shape != (*lead, 1):
        raise ValueError(
            f"egocentric_view: heading {tuple(heading.shape)} for panoramas {tuple(rgb.shape)}"
        )
    pano = torch.cat([rgb.float() / 255.0, depth.float() / depth_scale], dim=-1)
    pano = pano.reshape(-1, h, w, 4)
    centre = torch.round(-heading.reshape(-1).double() * w / (2 * math.pi)).long()
    half = w // 8
    cols = (centre[:, None] + torch.arange(-half, half)) % w  # [N, W / 4], left to right
    rows = torch.arange(pano.shape[0])[:, None]
    view = pano[rows, :, cols]  # advanced indices first: [N, W / 4, H, 4]
    return view.permute(0, 2, 1, 3).reshape(*lead, h, 2 * half, 4)
