"""Angle and sector conventions shared by every layer.

World frame: x and y horizontal, z up, metres. A heading (yaw) is measured counter-clockwise from
world +x, in radians. The 360 degree panorama has a fixed global orientation: column ``c`` of a
``W``-column panorama looks at world yaw ``-c * 2 pi / W`` (columns run clockwise, like a person
turning right), so column 0 faces yaw 0 whatever the agent's heading.

Direction sectors: ``N_SECTORS`` = 24 sectors of 15 degrees; sector ``s`` is centred on world yaw
``s * 15`` degrees (counter-clockwise). Because turns are 15 degrees and start headings are
multiples of 15 degrees, the agent always faces a sector centre exactly.
"""

from __future__ import annotations

import math

import numpy as np

N_SECTORS = 24
SECTOR_RAD = 2 * math.pi / N_SECTORS
TURN_RAD = math.radians(15.0)
FORWARD_M = 0.25


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle to [-pi, pi)."""
    return (
        (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
        if isinstance(a, np.ndarray)
        else ((a + math.pi) % (2 * math.pi) - math.pi)
    )


def yaw_to_sector(yaw: float | np.ndarray) -> int | np.ndarray:
    """Index of the 15 degree sector holding world yaw ``yaw`` (sector s is centred on s*15 deg)."""
    s = np.floor(np.asarray(yaw) / SECTOR_RAD + 0.5).astype(np.int64) % N_SECTORS
    return int(s) if s.ndim == 0 else s


def sector_to_yaw(sector: int | np.ndarray) -> float | np.ndarray:
    """World yaw (radians, in [0, 2 pi)) of the centre of ``sector``."""
    return (
        (np.asarray(sector) % N_SECTORS) * SECTOR_RAD
        if isinstance(sector, np.ndarray)
        else ((sector % N_SECTORS) * SECTOR_RAD)
    )


def sector_distance(a: int | np.ndarray, b: int | np.ndarray) -> int | np.ndarray:
    """Circular distance in sectors between ``a`` and ``b`` (0..12)."""
    d = np.abs(np.asarray(a) - np.asarray(b)) % N_SECTORS
    d = np.minimum(d, N_SECTORS - d)
    return int(d) if d.ndim == 0 else d


def column_yaw(width: int) -> np.ndarray:
    """World yaw (radians) of the centre of each panorama column."""
    return -np.arange(width) * (2 * np.pi / width)


def row_elevation(height: int, vertical_fov: float) -> np.ndarray:
    """Elevation (radians) of the centre of each panorama row: ``+vertical_fov / 2`` at the top
    edge to ``-vertical_fov / 2`` at the bottom edge (``vertical_fov`` in radians)."""
    return vertical_fov / 2 - (np.arange(height) + 0.5) * (vertical_fov / height)


def columns_per_sector(width: int) -> int:
    if width % N_SECTORS:
        raise ValueError(f"panorama width {width} is not divisible by {N_SECTORS}")
    return width // N_SECTORS


def heading_to_yaw_steps(heading: float) -> int:
    """Heading as a whole number of 15 degree steps (0..23)."""
    return int(round(heading / TURN_RAD)) % N_SECTORS
