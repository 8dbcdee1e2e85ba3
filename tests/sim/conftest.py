"""A small hand-built house shared by the simulator tests.

Two rooms side by side (x 0..4 and 4..7, y 0..3) joined by a 0.9 m door at (4, 1.5) in the shared
wall, a wardrobe against the top wall of room 0 and a bed and a plant in room 1.
"""

from __future__ import annotations

import math

import pytest

from topovln.world.house import Door, Furniture, House, Material, Room, WallSegment

T = 0.1  # wall thickness
H = 2.6  # ceiling height
PAINT = Material("white paint", (0.9, 0.9, 0.88))
BLUE = Material("blue paint", (0.5, 0.6, 0.85))
OAK = Material("oak wood", (0.7, 0.53, 0.36), 0.6)
RED_FABRIC = Material("red fabric", (0.62, 0.2, 0.2), 0.95)
LEAVES = Material("green leaves", (0.22, 0.5, 0.22))
# Back against the wall y = 3, so its front faces -y (yaw pi, see Furniture).
WARDROBE = Furniture(0, "wardrobe", 0, 3.0, 3.0 - T / 2 - 0.3, math.pi, (1.0, 0.6), 2.0, OAK)


def two_room_house() -> House:
    rooms = (
        Room(0, "bedroom", 0.0, 0.0, 4.0, 3.0, OAK, PAINT),
        Room(1, "living room", 4.0, 0.0, 7.0, 3.0, Material("grey tiles", (0.6, 0.6, 0.62)), BLUE),
    )
    door = Door(0, 4.0, 1.5, "y", 0.9, (0, 1))
    gap0, gap1 = 1.5 - 0.45, 1.5 + 0.45
    walls = (
        WallSegment(3.5, 0.0, 7.0 + T, T, H, PAINT),  # y = 0
        WallSegment(3.5, 3.0, 7.0 + T, T, H, PAINT),  # y = 3
        WallSegment(0.0, 1.5, T, 3.0 + T, H, PAINT),  # x = 0
        WallSegment(7.0, 1.5, T, 3.0 + T, H, BLUE),  # x = 7
        WallSegment(4.0, gap0 / 2, T, gap0, H, PAINT),  # x = 4, below the door
        WallSegment(4.0, (gap1 + 3.0) / 2, T, 3.0 - gap1, H, PAINT),  # x = 4, above the door
    )
    furniture = (
        WARDROBE,
        Furniture(1, "bed", 1, 5.8, 1.5, math.pi / 2, (1.4, 2.0), 0.9, RED_FABRIC),
        Furniture(2, "plant", 1, 6.6, 2.6, 0.0, (0.4, 0.4), 1.1, LEAVES),
    )
    return House(
        seed=0,
        config={},
        rooms=rooms,
        doors=(door,),
        furniture=furniture,
        walls=walls,
        ceiling_height=H,
        wall_thickness=T,
    )


@pytest.fixture(scope="session")
def house() -> House:
    return two_room_house()
