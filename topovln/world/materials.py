"""Surface palettes: which materials room types and furniture categories are drawn from.

Each room type has characteristic floor and wall surfaces (tiles in bathrooms, wood in bedrooms,
carpet in offices ...), but a house picks one colour from a palette per room type and jitters it
per room, so appearance tells a room's type only statistically, never as a lookup table.

Example:
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> style = HouseStyle(rng)
    >>> style.floor("bathroom", rng).name.endswith(("tiles", "stone", "vinyl"))
    True
"""

from __future__ import annotations

import numpy as np

from topovln.world.house import Material

RGB = tuple[float, float, float]

# surface kind -> (roughness, ((colour name, rgb), ...))
SURFACES: dict[str, tuple[float, tuple[tuple[str, RGB], ...]]] = {
    "wood": (
        0.6,
        (
            ("oak", (0.70, 0.53, 0.36)),
            ("walnut", (0.42, 0.28, 0.18)),
            ("birch", (0.85, 0.74, 0.58)),
            ("cherry", (0.60, 0.32, 0.22)),
            ("grey", (0.55, 0.52, 0.48)),
        ),
    ),
    "tiles": (
        0.3,
        (
            ("white", (0.92, 0.92, 0.90)),
            ("grey", (0.62, 0.63, 0.65)),
            ("blue", (0.45, 0.62, 0.78)),
            ("beige", (0.85, 0.78, 0.65)),
            ("black", (0.15, 0.15, 0.17)),
            ("green", (0.48, 0.66, 0.55)),
        ),
    ),
    "carpet": (
        0.95,
        (
            ("grey", (0.50, 0.50, 0.52)),
            ("blue", (0.25, 0.33, 0.55)),
            ("green", (0.32, 0.48, 0.35)),
            ("beige", (0.78, 0.72, 0.60)),
            ("red", (0.55, 0.18, 0.18)),
        ),
    ),
    "stone": (
        0.5,
        (
            ("slate", (0.35, 0.37, 0.40)),
            ("sandstone", (0.80, 0.70, 0.52)),
            ("marble", (0.90, 0.89, 0.86)),
        ),
    ),
    "vinyl": (
        0.7,
        (
            ("white", (0.88, 0.88, 0.86)),
            ("grey", (0.58, 0.58, 0.58)),
            ("cream", (0.90, 0.86, 0.74)),
        ),
    ),
    "paint": (
        0.9,
        (
            ("white", (0.93, 0.93, 0.91)),
            ("cream", (0.93, 0.89, 0.78)),
            ("beige", (0.84, 0.77, 0.64)),
            ("light blue", (0.68, 0.80, 0.90)),
            ("sage green", (0.66, 0.75, 0.62)),
            ("lavender", (0.76, 0.70, 0.85)),
            ("light grey", (0.75, 0.76, 0.77)),
            ("yellow", (0.93, 0.85, 0.52)),
            ("terracotta", (0.78, 0.47, 0.35)),
            ("dark green", (0.22, 0.38, 0.30)),
            ("navy", (0.18, 0.23, 0.40)),
            ("burgundy", (0.45, 0.15, 0.20)),
        ),
    ),
    "fabric": (
        0.95,
        (
            ("grey", (0.52, 0.53, 0.55)),
            ("blue", (0.25, 0.35, 0.60)),
            ("beige", (0.80, 0.73, 0.60)),
            ("green", (0.35, 0.50, 0.35)),
            ("red", (0.62, 0.20, 0.20)),
            ("white", (0.90, 0.90, 0.88)),
        ),
    ),
    "leather": (0.5, (("brown", (0.40, 0.24, 0.14)), ("black", (0.10, 0.10, 0.10)))),
    "metal": (
        0.3,
        (
            ("steel", (0.72, 0.73, 0.75)),
            ("white", (0.93, 0.93, 0.93)),
            ("black", (0.12, 0.12, 0.13)),
        ),
    ),
    "ceramic": (0.2, (("white", (0.95, 0.95, 0.95)), ("ivory", (0.93, 0.90, 0.82)))),
    "glass": (0.05, (("clear", (0.78, 0.86, 0.88)), ("frosted", (0.86, 0.89, 0.90)))),
    "plastic": (0.6, (("black", (0.08, 0.08, 0.09)), ("white", (0.92, 0.92, 0.92)))),
    "laminate": (
        0.6,
        (("white", (0.92, 0.92, 0.90)), ("grey", (0.60, 0.60, 0.62)), ("oak", (0.72, 0.58, 0.40))),
    ),
    "felt": (
        0.95,
        (("green", (0.10, 0.45, 0.22)), ("blue", (0.12, 0.25, 0.55)), ("red", (0.55, 0.10, 0.12))),
    ),
    "leaves": (0.8, (("green", (0.22, 0.50, 0.22)), ("dark green", (0.12, 0.32, 0.15)))),
}

# Room type -> surface kinds its floor may be made of, and wall paint colours it favours.
ROOM_FLOORS: dict[str, tuple[str, ...]] = {
    "bedroom": ("wood", "wood", "carpet"),
    "bathroom": ("tiles", "tiles", "stone"),
    "kitchen": ("tiles", "stone", "vinyl"),
    "living room": ("wood", "wood", "carpet", "stone"),
    "dining room": ("wood", "stone"),
    "office": ("carpet", "carpet", "wood"),
    "hallway": ("wood", "stone", "tiles"),
    "laundry room": ("vinyl", "tiles"),
    "game room": ("carpet", "wood"),
}
ROOM_WALLS: dict[str, tuple[str, ...]] = {
    "bedroom": ("light blue", "lavender", "sage green", "beige", "cream"),
    "bathroom": ("white", "light blue", "light grey"),
    "kitchen": ("white", "yellow", "cream", "light grey"),
    "living room": ("beige", "cream", "terracotta", "sage green", "white"),
    "dining room": ("cream", "terracotta", "burgundy", "beige"),
    "office": ("light grey", "white", "navy", "sage green"),
    "hallway": ("white", "cream", "light grey"),
    "laundry room": ("white", "light grey"),
    "game room": ("dark green", "navy", "burgundy"),
}
EXTERIOR_WALL = Material("white render", (0.85, 0.84, 0.80), 0.9)

# Furniture category -> surface kinds its material may be made of.
FURNITURE_SURFACES: dict[str, tuple[str, ...]] = {
    "bed": ("fabric",),
    "nightstand": ("wood", "laminate"),
    "wardrobe": ("wood", "laminate"),
    "toilet": ("ceramic",),
    "sink": ("ceramic",),
    "bathtub": ("ceramic",),
    "fridge": ("metal",),
    "stove": ("metal",),
    "counter": ("stone", "wood", "laminate"),
    "sofa": ("fabric", "leather"),
    "tv": ("plastic",),
    "coffee table": ("wood", "glass"),
    "pool table": ("felt",),
    "dining table": ("wood", "glass"),
    "chair": ("wood", "plastic", "fabric"),
    "desk": ("wood", "laminate"),
    "bookshelf": ("wood", "laminate"),
    "plant": ("leaves",),
    "washing machine": ("metal",),
    "dryer": ("metal",),
    "armchair": ("fabric", "leather"),
    "dresser": ("wood", "laminate"),
    "shower": ("glass",),
    "cabinet": ("wood", "laminate"),
}

JITTER = 0.03  # per-channel colour jitter; small enough that the colour name stays true


def _jittered(kind: str, colour: str, rgb: RGB, rng: np.random.Generator) -> Material:
    rough = SURFACES[kind][0]
    c = [float(v) for v in np.clip(np.asarray(rgb) + rng.uniform(-JITTER, JITTER, 3), 0.0, 1.0)]
    return Material(f"{colour} {kind}", (round(c[0], 3), round(c[1], 3), round(c[2], 3)), rough)


def _pick(
    kind: str, rng: np.random.Generator, names: tuple[str, ...] | None = None
) -> tuple[str, RGB]:
    palette = SURFACES[kind][1]
    if names is not None:
        palette = tuple(p for p in palette if p[0] in names)
    return palette[int(rng.integers(len(palette)))]


class HouseStyle:
    """One house's choice of colours: a floor and a wall colour per room type, and a material per
    (room, furniture category), each jittered per room so no two rooms are identical."""

    def __init__(self, rng: np.random.Generator) -> None:
        self._floors: dict[str, tuple[str, str, RGB]] = {}
        self._walls: dict[str, tuple[str, RGB]] = {}
        for rtype, kinds in ROOM_FLOORS.items():
            kind = kinds[int(rng.integers(len(kinds)))]
            self._floors[rtype] = (kind, *_pick(kind, rng))
            self._walls[rtype] = _pick("paint", rng, ROOM_WALLS[rtype])
        self._furniture: dict[tuple[int, str], Material] = {}

    def floor(self, room_type: str, rng: np.random.Generator) -> Material:
        kind, colour, rgb = self._floors[room_type]
        return _jittered(kind, colour, rgb, rng)

    def wall(self, room_type: str, rng: np.random.Generator) -> Material:
        colour, rgb = self._walls[room_type]
        return _jittered("paint", colour, rgb, rng)

    def furniture(self, room_id: int, category: str, rng: np.random.Generator) -> Material:
        """Pieces of one category in one room share a material (a set of dining chairs)."""
        key = (room_id, category)
        if key not in self._furniture:
            kinds = FURNITURE_SURFACES[category]
            kind = kinds[int(rng.integers(len(kinds)))]
            self._furniture[key] = _jittered(kind, *_pick(kind, rng), rng)
        return self._furniture[key]
