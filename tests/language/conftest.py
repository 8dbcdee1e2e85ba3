"""A small hand-built house, door-to-door paths through it (independent of the world generator),
and helpers that build and edit instructions by hand (as fixtures: the tests import nothing).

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

from dataclasses import replace
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest

from topovln.language.claims import Claim, Instruction
from topovln.language.lexicon import find_mentions
from topovln.language.polyline import arc_lengths, nearest_vertex, point_at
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
    for r0, r1 in zip(rooms[:-1], rooms[1:], strict=False):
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
        if all(
            not (x0 - 0.35 <= p[0] <= x1 + 0.35 and y0 - 0.35 <= p[1] <= y1 + 0.35)
            for x0, y0, x1, y1 in fp
        ):
            return p


def hand_paths(house: House, n: int, seed: int) -> list[np.ndarray]:
    """``n`` door-to-door paths between random points of different rooms."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        ra, rb = rng.choice(len(house.rooms), size=2, replace=False)
        out.append(
            door_path(house, free_point(house, rng, int(ra)), free_point(house, rng, int(rb)))
        )
    return out


def arc_of(path: np.ndarray, xy: tuple[float, float]) -> float:
    """Arc length of the path point nearest to ``xy`` (sampled every centimetre)."""
    cum = arc_lengths(path)
    ss = np.arange(0.0, cum[-1], 0.01)
    pts = point_at(path, cum, ss)
    return float(ss[np.argmin(np.linalg.norm(pts - np.asarray(xy), axis=1))])


def build(text: str, path: np.ndarray, items: list[tuple], start_heading=None) -> Instruction:
    """An instruction whose claims are ``(phrase, kind, s, fields)`` items, phrases found in
    ``text`` in order."""
    cum, claims, cursor = arc_lengths(path), [], 0
    for phrase, kind, s, fields in items:
        a = text.index(phrase, cursor)
        cursor = a + len(phrase)
        xy = point_at(path, cum, s)
        claims.append(
            Claim(
                kind=kind,
                span=(a, cursor),
                s=s,
                xy=(float(xy[0]), float(xy[1])),
                vertex=nearest_vertex(path, xy),
                **{"word": kind, **fields},
            )
        )
    return Instruction(text, tuple(claims), "detailed", start_heading)


def reword(ins: Instruction, old: str, new: str, start: int = 0) -> Instruction:
    """``ins`` with the first ``old`` at or after ``start`` replaced by ``new``, spans kept on
    their words."""
    i = ins.text.index(old, start)
    end, d = i + len(old), len(new) - len(old)
    claims = []
    for c in ins.claims:
        a, b = c.span
        if a >= end:
            a, b = a + d, b + d
        elif b >= end:
            b += d
        claims.append(replace(c, span=(a, b)))
    return replace(ins, text=ins.text[:i] + new + ins.text[end:], claims=tuple(claims))


ROOM_CLAIMS = ("exit", "enter", "traverse", "stop")


def mutants(house: House, ins: Instruction) -> list[tuple[str, Instruction]]:
    """Deliberately false versions of ``ins``: each turn or side word flipped, each distance
    changed by 3 m, and the last room named swapped for a room of another type."""
    text, out = ins.text, []
    flip = {"left": "right", "right": "left"}
    for c in ins.claims:
        span = text[c.span[0] : c.span[1]]
        words = [m for m in find_mentions(span) if m.kind == "side" and m.value in flip]
        if c.kind in ("turn", "door", "enter", "landmark") and words:
            m = words[0]
            out.append((f"flip {c.kind}", reword(ins, m.value, flip[m.value], c.span[0] + m.start)))
        numbers = [m for m in find_mentions(span) if m.kind == "number"]
        if c.kind == "distance" and numbers:
            m = numbers[0]
            old = span[m.start : m.end]
            out.append(("distance", reword(ins, old, str(int(m.value) + 3), c.span[0] + m.start)))
    named = [c for c in ins.claims if c.kind in ROOM_CLAIMS and c.room is not None]
    if named and named[-1].kind != "exit":
        k = ins.claims.index(named[-1])
        last = ins.claims[k]
        m = next(m for m in find_mentions(text[last.span[0] : last.span[1]]) if m.kind == "room")
        true = {last.room_type, house.room_at(*ins.claims[-1].xy).type, "hallway"}
        if last.kind == "stop" and last.door is not None:  # a doorway belongs to both rooms
            true |= {house.room(r).type for r in house.doors[last.door].rooms}
        other = next(r for r in house.rooms if r.type not in true)
        at = last.span[0] + m.start
        bad = reword(ins, text[at : last.span[0] + m.end], other.type, at)
        claims = list(bad.claims)
        claims[k] = replace(claims[k], room=other.id, room_type=other.type)
        out.append(("final room", replace(bad, claims=tuple(claims))))
    return out


@pytest.fixture(scope="session")
def house() -> House:
    return hand_house()


@pytest.fixture(scope="session")
def tools() -> SimpleNamespace:
    """The helpers above, for tests: ``tools.build``, ``tools.reword``, ``tools.arc_of``,
    ``tools.hand_paths``, ``tools.mutants``."""
    return SimpleNamespace(
        build=build, reword=reword, arc_of=arc_of, hand_paths=hand_paths, mutants=mutants
    )
