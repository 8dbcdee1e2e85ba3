"""Basic colour names for material colours, from lightness, chroma and hue in CIELAB.

Only clear cases get a name: colours near a hue boundary or between grey and coloured are left
unnamed, so a colour the generator names is one a person would agree with.

Example:
    >>> colour_name((0.25, 0.35, 0.60))
    'blue'
    >>> colour_name((0.62, 0.63, 0.65))
    'grey'
"""

from __future__ import annotations

import math

import numpy as np
from skimage.color import rgb2lab

# Hue families (CIELAB hue angle in degrees, start of each range); a hue within GUARD_DEG of a
# boundary gets no name.
_HUES = ((40.0, "orange"), (110.0, "green"), (200.0, "blue"), (300.0, "purple"), (345.0, "red"))
GUARD_DEG = 4.0
GREY_MAX_CHROMA = 8.0  # below: achromatic (white / grey / black)
COLOUR_MIN_CHROMA = 12.0  # below (and above GREY_MAX_CHROMA): too faint to name


def _hue_family(h: float) -> str | None:
    for start, _ in _HUES:
        if abs((h - start + 180.0) % 360.0 - 180.0) < GUARD_DEG:
            return None
    family = "red"
    for start, name in _HUES:
        if h >= start:
            family = name
    return family


def colour_name(rgb: tuple[float, float, float]) -> str | None:
    """The basic colour term for ``rgb`` (sRGB values in [0, 1]), or None when no term fits
    clearly. Terms: white, grey, black, red, pink, orange, brown, beige, yellow, green, blue,
    purple."""
    c = np.asarray(rgb, dtype=np.float64)
    if c.shape != (3,) or not np.all((c >= 0) & (c <= 1)):
        raise ValueError(f"colour_name: rgb must be three values in [0, 1], got {rgb!r}")
    lum, a, b = rgb2lab(c[None, None, :])[0, 0]
    chroma, hue = math.hypot(a, b), math.degrees(math.atan2(b, a)) % 360.0
    if chroma < GREY_MAX_CHROMA:
        if lum >= 85:
            return "white"
        if lum <= 22:
            return "black"
        return "grey" if 30 <= lum <= 80 else None
    if chroma < COLOUR_MIN_CHROMA:
        return None
    family = _hue_family(hue)
    if family == "red":
        return "pink" if lum > 70 else "red"
    if family == "orange":  # the warm range: browns, beiges, oranges, yellows
        if lum < 50:
            return "brown"
        if chroma < 28 and lum >= 65:
            return "beige"
        if chroma >= 35:
            return "orange" if hue < 70 else "yellow" if hue >= 80 else None
        return "brown" if lum < 68 else None
    return family
