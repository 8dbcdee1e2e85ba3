"""A small hand-built house and door-to-door paths through it, independent of the world generator.

Layout (metres): a hallway along y in [3, 5]; below it bedroom 0 and the kitchen, above it bedroom
3 and the living room. Two bedrooms, so room references need disambiguation.

    y=9 +-----------+-----------+
        | bedroom 3 |  living 4 |
    y=5 +---d2------+--d3-------+
        |        hallway 2      |
    y=3 +---d0--+------d1-------+
        | bed 0 d4  kitchen 1   |
    y=0 +-------+---------------+
        x=0     4               10
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from topovln.world.house import Door, Furniture, House, Material, Room


def _m(name: str, rgb: tuple[float, float, float]) -> Material:
    return Material(name, rgb)


def hand_house() -> House:
    floor = _m("oak wood", (0.70, 0.53, 0.36))
    rooms = (
        Room(0, "bedroom", 0, 0, 4, 3, floor, _m("light blue paint", (0.68, 0.80, 0.90))),
        Room(1, "kitchen", 4, 0, 10, 3, floor, _m("white paint", (0.93, 0.93, 0.91))),
        Room(2, "hallway", 0, 3, 10, 5, floor, _m("cream paint", (0.93, 0.89, 0.78))),
        Room(3, "bedroom", 0, 5, 5, 9, floor, _m("beige paint", (0.84, 0.77, 0.64))),
        Room(4, "living room", 5, 5, 10, 9, floor, _m("terracotta paint", (0.78, 0.47, 0.35))),
    )
    doors = (
        Door(0, 2.0, 3.0, "x", 0.9, (0, 2)),
        Door(1, 7.0, 3.0, "x", 0.9, (1, 2)),
        Door(2, 1.5, 5.0, "x", 0.9, (2, 3)),
        Door(3, 6.0, 5.0, "x", 0.9, (2, 4)),
        Door(4, 4.0, 1.5, "y", 0.9, (0, 1)),
    )
    spec = [  # category, room, x, y, size, rgb
        ("bed", 0, 1.0, 1.3, (1.4, 2.0), (0.25, 0.35, 0.60)),
        ("nightstand", 0, 2.2, 0.35, (0.5, 0.5), (0.42, 0.28, 0.18)),
        ("wardrobe", 0, 3.6, 2.5, (0.6, 0.8), (0.42, 0.28, 0.18)),
        ("fridge", 1, 9.6, 2.5, (0.7, 0.7), (0.72, 0.73, 0.75)),
        ("counter", 1, 7.5, 0.35, (3.0, 0.6), (0.35, 0.37, 0.40)),
        ("stove", 1, 5.2, 0.35, (0.8, 0.6), (0.12, 0.12, 0.13)),
        ("plant", 2, 9.7, 4.0, (0.4, 0.4), (0.22, 0.50, 0.22)),
        ("bookshelf", 2, 4.0, 4.8, (1.2, 0.3), (0.60, 0.32, 0.22)),
        ("bed", 3, 1.5, 7.8, (1.6, 2.0), (0.62, 0.20, 0.20)),
        ("desk", 3, 4.4, 6.0, (0.6, 1.2), (0.92, 0.92, 0.90)),
        ("sofa", 4, 7.5, 8.5, (2.2, 0.9), (0.25, 0.35, 0.60)),
        ("tv", 4, 7.5, 5.3, (1.4, 0.3), (0.08, 0.08, 0.09)),
        ("coffee table", 4, 7.5, 7.2, (1.2, 0.6), (0.42, 0.28, 0.18)),
        ("armchair", 4, 9.4, 6.8, (0.8, 0.8), (0.40, 0.24, 0.14)),
    ]
    furniture = tuple(
        Furniture(i, cat, room, x, y, 0.0, size, 0.8, _m(cat, rgb))
        for i, (cat, room, x, y, size, rgb) in enumerate(spec)
    )
    return House(0, {}, rooms, doors, furniture, walls=())


def door_path(house: House, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A plausible walking polyline from ``a`` to ``b``: through the doors of the fewest-metres
    room sequence, approaching each door square-on from 0.6 m away."""
    ra, rb = house.room_at(*a).id, house.room_at(*b).id
    g = nx.Graph()
    for d in house.doors:
        g.add_edge(*d.rooms, door=d)
    rooms = nx.shortest_path(g, ra, rb)
    pts = [np.asarray(a, dtype=float)]
    for r0, r1 in zip(rooms[:-1], rooms[1:]):
        d = g.edges[r0, r1]["door"]
        c0 = np.array(house.room(r0).center)
        normal = np.array([0.0, 1.0]) if d.axis == "x" else np.array([1.0, 0.0])
        if normal @ (c0 - [d.x, d.y]) < 0:
            normal = -normal
        pts += [np.array([d.x, d.y]) + 0.6 * normal, np.array([d.x, d.y]) - 0.6 * normal]
    pts.append(np.asarray(b, dtype=float))
    return np.array(pts)


def free_point(house: House, rng: np.random.Generator, room_id: int) -> np.ndarray:
    """A point of ``room_id`` 0.5 m clear of its walls and 0.35 m clear of furniture."""
    r = house.room(room_id)
    while True:
        p = rng.uniform([r.x0 + 0.5, r.y0 + 0.5], [r.x1 - 0.5, r.y1 - 0.5])
        fp = [f.footprint for f in house.furniture]
        if all(not (x0 - 0.35 <= p[0] <= x1 + 0.35 and y0 - 0.35 <= p[1] <= y1 + 0.35) for x0, y0, x1, y1 in fp):
            return p


def hand_paths(house: House, n: int, seed: int) -> list[np.ndarray]:
    """``n`` door-to-door paths between random points of different rooms."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        ra, rb = rng.choice(len(house.rooms), size=2, replace=False)
        out.append(door_path(house, free_point(house, rng, int(ra)), free_point(house, rng, int(rb))))
    return out


@pytest.fixture(scope="session")
def house() -> House:
    return hand_house()
