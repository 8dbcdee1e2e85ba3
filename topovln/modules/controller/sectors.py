"""Torch versions of the sector conventions of `topovln.world.geometry` (batched, any device).

Sector ``s`` is centred on world yaw ``s * 15`` degrees, counter-clockwise; indices wrap at 24.
"""

from __future__ import annotations

import torch

from topovln.world.geometry import N_SECTORS, SECTOR_RAD


def yaw_to_sector(yaw: torch.Tensor) -> torch.Tensor:
    """Sector index (int64, 0..23) holding each yaw in radians, as `geometry.yaw_to_sector`."""
    return torch.floor(yaw / SECTOR_RAD + 0.5).long() % N_SECTORS


def sector_offset(target: torch.Tensor, current: torch.Tensor) -> torch.Tensor:
    """Counter-clockwise sector steps (0..23) from ``current`` to ``target``."""
    return (target - current) % N_SECTORS


def sector_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Circular distance in sectors (0..12), as `geometry.sector_distance`."""
    d = sector_offset(a, b)
    return torch.minimum(d, N_SECTORS - d)
