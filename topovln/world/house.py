"""The house: plain, serialisable data (rooms, doors, walls, furniture, materials).

A house is generated once from a seed (see :mod:`topovln.world.generator`) and then only read:
the simulator builds a SAPIEN scene from it, the navigation grid rasterises it, the language
generator describes it. ``to_json`` gives identical bytes for identical houses, so the same seed
gives the same file.

Rooms are axis-aligned rectangles ``(x0, y0, x1, y1)`` in metres measured between wall centre
lines; walls have a thickness and doors are gaps in the shared wall between two rooms.

Example:
    >>> from topovln.world import generate_house, House
    >>> house = generate_house(seed=3)
    >>> House.from_json(house.to_json()) == house
    True
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

ROOM_TYPES = (
    "bedroom",
    "bathroom",
    "kitchen",
    "living room",
    "dining room",
    "office",
    "hallway",
    "laundry room",
    "game room",
)

FURNITURE_CATEGORIES = (
    "bed",
    "nightstand",
    "wardrobe",
    "toilet",
    "sink",
    "bathtub",
    "fridge",
    "stove",
    "counter",
    "sofa",
    "tv",
    "coffee table",
    "pool table",
    "dining table",
    "chair",
    "desk",
    "bookshelf",
    "plant",
    "washing machine",
    "dryer",
    "armchair",
    "dresser",
    "shower",
    "cabinet",
)
# Semantic ids: 0 = nothing, 1 = floor, 2 = wall, 3 = ceiling, 4 = door frame, furniture from 10.
SEMANTIC_FLOOR, SEMANTIC_WALL, SEMANTIC_CEILING, SEMANTIC_DOOR = 1, 2, 3, 4
FURNITURE_SEMANTIC_OFFSET = 10


def category_id(category: str) -> int:
    """Semantic id of a furniture category."""
    return FURNITURE_SEMANTIC_OFFSET + FURNITURE_CATEGORIES.index(category)


@dataclass(frozen=True)
class Material:
    """A named surface appearance; ``rgb`` in [0, 1]."""

    name: str
    rgb: tuple[float, float, float]
    roughness: float = 0.8


@dataclass(frozen=True)
class Room:
    id: int
    type: str
    x0: float
    y0: float
    x1: float
    y1: float
    floor: Material
    wall: Material

    @property
    def center(self) -> tuple[float, float]:
        return ((self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2)

    @property
    def area(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        return (self.x0 + margin <= x <= self.x1 - margin) and (
            self.y0 + margin <= y <= self.y1 - margin
        )


@dataclass(frozen=True)
class Door:
    """A gap of ``width`` metres centred on ``(x, y)`` in a wall along ``axis`` ("x": the wall runs
    along x, so the door is crossed by moving in y; "y": the other way), joining ``rooms``."""

    id: int
    x: float
    y: float
    axis: str
    width: float
    rooms: tuple[int, int]


@dataclass(frozen=True)
class Furniture:
    """A box-shaped piece of furniture in room ``room``, standing on the floor.

    In its own frame the piece is ``size = (width, depth)`` metres: width along local x, depth
    along local y, and its front (where a person stands or sits to use it) faces local +y. The
    local frame is turned by ``yaw`` (counter-clockwise, a multiple of pi/2) and centred on
    ``(x, y)``, so the front faces world yaw ``yaw + pi/2``: a piece with its back to a wall at
    the room's low-y side has yaw 0, one against the high-x wall has yaw pi/2. ``height`` is its
    top above the floor."""

    id: int
    category: str
    room: int
    x: float
    y: float
    yaw: float
    size: tuple[float, float]
    height: float
    material: Material

    @property
    def footprint(self) -> tuple[float, float, float, float]:
        """Axis-aligned footprint (x0, y0, x1, y1) after rotation by yaw (a multiple of 90 deg)."""
        sx, sy = self.size
        if round(self.yaw / (3.141592653589793 / 2)) % 2:
            sx, sy = sy, sx
        return (self.x - sx / 2, self.y - sy / 2, self.x + sx / 2, self.y + sy / 2)


@dataclass(frozen=True)
class WallSegment:
    """A wall box: centre (x, y), extent (sx, sy) on the floor, from the floor to ``height``.

    A wall between two rooms is two boxes of half the wall thickness, one facing each room in that
    room's wall material; ``room`` is the room a box faces, -1 for the outer skin of the house."""

    x: float
    y: float
    sx: float
    sy: float
    height: float
    material: Material
    room: int = -1


@dataclass(frozen=True)
class House:
    seed: int
    config: dict[str, Any]
    rooms: tuple[Room, ...]
    doors: tuple[Door, ...]
    furniture: tuple[Furniture, ...]
    walls: tuple[WallSegment, ...]
    ceiling_height: float = 2.6
    wall_thickness: float = 0.1
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return (
            min(r.x0 for r in self.rooms),
            min(r.y0 for r in self.rooms),
            max(r.x1 for r in self.rooms),
            max(r.y1 for r in self.rooms),
        )

    @property
    def area(self) -> float:
        return sum(r.area for r in self.rooms)

    @property
    def name(self) -> str:
        """How messages name the house: its scene id."""
        return scene_id(self.seed)

    def room(self, room_id: int) -> Room:
        return self.rooms[room_id]

    def room_at(self, x: float, y: float) -> Room | None:
        """The room whose interior (inside the wall faces) holds (x, y), or None."""
        half = self.wall_thickness / 2
        for r in self.rooms:
            if r.contains(x, y, margin=half):
                return r
        # In a door gap: count it as the nearer room.
        for r in self.rooms:
            if r.contains(x, y, margin=-half):
                return r
        return None

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True, separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str, source: str = "<string>") -> House:
        """Parse a house; a malformed document raises ``ValueError`` naming ``source`` and the
        field."""
        from topovln.world.house_io import house_from_dict

        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"{source}: not valid house JSON ({e})") from None
        return house_from_dict(data, source)


def scene_id(seed: int) -> str:
    """The scene id of the generated house with this seed (episode files' ``scene_id``)."""
    return f"house-{seed:04d}"
