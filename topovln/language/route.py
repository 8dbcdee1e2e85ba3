"""What a path does in a house, as the instruction generator sees it.

The path is resampled, simplified (Douglas-Peucker) to remove grid jitter, and read as: turns
(bends of one sign merged, classified by the net heading change), room visits (``House.room_at``
along the path, door-gap flicker merged away), door crossings with the side each door lies on,
furniture passed near the path with its side, and what surrounds the goal.

Example:
    >>> route = analyse_route(house, path, InstructionConfig())  # doctest: +SKIP
    >>> [house.room(v.room).type for v in route.visits]  # doctest: +SKIP
    ['bedroom', 'hallway', 'kitchen']
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from skimage.measure import approximate_polygon

from topovln.language.config import InstructionConfig
from topovln.language.polyline import (
    arc_lengths,
    as_path,
    cross2,
    point_at,
    rect_distance,
    resample,
)
from topovln.world.geometry import wrap_angle
from topovln.world.house import House

MIN_VISIT_M = 0.3  # shorter room runs are door-gap flicker
BEND_NOISE_DEG = 15.0  # bends below this do not disturb a side or a straight stretch
CLEAR_M = 1.0  # a turn is described only with no other bend this close before or after it
END_MARGIN_M = 0.5  # turns and landmarks this close to either end are left to the start / stop
DOOR_MATCH_M = 1.5  # a room change is put down to a door whose centre is this close
DOOR_PASS_M = 2.5  # doors passed within this distance count for "the second door on your left"


@dataclass(frozen=True)
class Turn:
    s: float  # arc length of the first bend
    s_end: float  # arc length of the last bend
    angle: float  # net heading change, radians, counter-clockwise > 0
    clear: bool  # no other bend within CLEAR_M and away from the ends: safe to describe


@dataclass(frozen=True)
class Visit:
    room: int
    s0: float
    s1: float


@dataclass(frozen=True)
class Crossing:
    """Passing from visit ``index - 1`` into visit ``index`` at arc length ``s``."""

    index: int
    s: float
    door: int | None
    side: str | None  # "left" / "right" / "ahead": where the door was, seen from s_ref
    s_ref: float | None
    ordinal: int | None  # 1 + same-side doors of the room passed before it, when countable


@dataclass(frozen=True)
class Passing:
    furniture: int
    s: float  # where the path is nearest to the footprint
    distance: float
    side: str | None  # None when the path bends there or the piece is straight ahead


@dataclass(frozen=True)
class Route:
    path: np.ndarray  # the input polyline
    points: np.ndarray  # resampled points
    s: np.ndarray  # their arc lengths
    length: float
    simple: np.ndarray  # simplified polyline vertices
    simple_s: np.ndarray  # their arc lengths
    turns: tuple[Turn, ...]
    visits: tuple[Visit, ...]
    crossings: tuple[Crossing, ...]
    passings: tuple[Passing, ...]
    stop_furniture: tuple[int, ...]  # goal-room furniture near the goal, nearest first
    stop_door: int | None  # a door of the goal room at the goal
    stop_middle: bool  # the goal is near the goal room's centre

    def at(self, s: float) -> np.ndarray:
        return point_at(self.points, self.s, s)

    def direction(self, s: float) -> np.ndarray:
        """Unit direction of travel at ``s`` on the simplified polyline."""
        k = int(
            np.clip(np.searchsorted(self.simple_s, s, side="right") - 1, 0, len(self.simple) - 2)
        )
        d = self.simple[k + 1] - self.simple[k]
        return d / np.linalg.norm(d)

    def bends_between(self, a: float, b: float, min_deg: float = BEND_NOISE_DEG) -> bool:
        """Whether a bend of at least ``min_deg`` lies strictly inside arc range (a, b)."""
        return any(
            t.s_end > a and t.s < b and abs(math.degrees(t.angle)) >= min_deg for t in self.turns
        )

    def side_of(self, s: float, target: np.ndarray) -> tuple[str, float]:
        """Side of ``target`` seen from the path at ``s``, with its bearing (radians)."""
        d, v = self.direction(s), np.asarray(target) - self.at(s)
        ang = math.atan2(cross2(d, v), float(d @ v))
        return ("left" if ang > 0 else "right"), ang


def _simplify(points: np.ndarray, s: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    simple = approximate_polygon(points, tol)
    idx, j = [], 0
    for v in simple:  # approximate_polygon keeps input rows: find each, in order
        while not np.array_equal(points[j], v):
            j += 1
        idx.append(j)
    return points[idx], s[idx]


def _turns(simple: np.ndarray, simple_s: np.ndarray, length: float, cfg: InstructionConfig):
    seg = np.diff(simple, axis=0)
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    bends = [
        (simple_s[k], float(wrap_angle(heading[k] - heading[k - 1]))) for k in range(1, len(seg))
    ]
    clusters: list[list[tuple[float, float]]] = []
    for s, a in bends:
        last = clusters[-1] if clusters else None
        # One turn: same sign, bends close together, and at most a half turn in all (a path that
        # spirals round is several turns).
        if (
            last
            and np.sign(last[-1][1]) == np.sign(a)
            and s - last[-1][0] < cfg.turn_merge_m
            and s - last[0][0] < 2 * cfg.turn_merge_m
            and abs(sum(b for _, b in last) + a) <= math.pi
        ):
            last.append((s, a))
        else:
            clusters.append([(s, a)])
    raw = [(c[0][0], c[-1][0], sum(a for _, a in c)) for c in clusters]
    turns = []
    for i, (s0, s1, a) in enumerate(raw):
        others = [
            r for j, r in enumerate(raw) if j != i and abs(math.degrees(r[2])) >= BEND_NOISE_DEG
        ]
        clear = (
            s0 >= END_MARGIN_M
            and s1 <= length - END_MARGIN_M
            and all(r[0] > s1 + CLEAR_M or r[1] < s0 - CLEAR_M for r in others)
        )
        turns.append(Turn(float(s0), float(s1), a, clear))
    return tuple(turns)


def _room_ids(house: House, points: np.ndarray) -> np.ndarray:
    ids = np.array([getattr(house.room_at(x, y), "id", -1) for x, y in points])
    valid = np.flatnonzero(ids >= 0)
    if len(valid) == 0:
        raise ValueError("path: no point of the path lies in a room of the house")
    # Points outside every room (inside a wall's thickness) take the next valid sample's room.
    nearest = valid[np.clip(np.searchsorted(valid, np.arange(len(ids))), 0, len(valid) - 1)]
    return np.where(ids >= 0, ids, ids[nearest])


def _visits(ids: np.ndarray, s: np.ndarray) -> tuple[Visit, ...]:
    cuts = np.flatnonzero(np.diff(ids)) + 1
    runs = [
        [int(ids[a]), float(s[a]), float(s[b - 1])]
        for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(ids)], strict=True)
    ]
    for r, nxt in zip(runs[:-1], runs[1:], strict=False):  # runs meet halfway between samples
        r[2] = nxt[1] = (r[2] + nxt[1]) / 2
    # Interior runs shorter than MIN_VISIT_M join the run before them; the first and last runs
    # stay whatever their length: they are the start and goal rooms.
    i = 1
    while i < len(runs) - 1:
        if runs[i][2] - runs[i][1] >= MIN_VISIT_M:
            i += 1
            continue
        runs[i - 1][2] = runs[i][2]
        del runs[i]
        if runs[i][0] == runs[i - 1][0]:  # the neighbours were one room all along
            runs[i - 1][2] = runs[i][2]
            del runs[i]
    return tuple(Visit(*r) for r in runs)


def _door_side(route: Route, s_door: float, door_xy: np.ndarray) -> tuple[str | None, float | None]:
    """Side of a door as the walker sees it before heading for it: from just before the last
    turn towards it, or else from a little way back."""
    turns = [
        t.s - 0.2
        for t in route.turns
        if s_door - 3.0 <= t.s <= s_door and abs(math.degrees(t.angle)) >= BEND_NOISE_DEG
    ]
    for s_ref in turns[-1:] + [s_door - 1.5, s_door - 1.2, s_door - 2.0]:
        if s_ref < 1.0 or route.bends_between(s_ref - 1.0, s_ref + 0.1):
            continue
        if np.linalg.norm(door_xy - route.at(s_ref)) < 0.5:
            continue
        side, ang = route.side_of(s_ref, door_xy)
        deg = abs(math.degrees(ang))
        if deg <= 20:
            return "ahead", s_ref
        if 40 <= deg <= 140:
            return side, s_ref
    return None, None


def _passed_doors(route: Route, house: House, visit: Visit, s_stop: float, crossed: set[int]):
    """(arc length, side, bend-free) of the visit room's doors passed (not crossed) before
    ``s_stop``."""
    mask = (route.s >= visit.s0) & (route.s <= s_stop)
    pts, ss = route.points[mask], route.s[mask]
    out = []
    for door in house.doors:
        if visit.room not in door.rooms or door.id in crossed or len(pts) == 0:
            continue
        xy = np.array([door.x, door.y])
        d = np.linalg.norm(pts - xy, axis=1)
        j = int(np.argmin(d))
        if not 0.3 <= d[j] <= DOOR_PASS_M or ss[j] - visit.s0 < 0.2 or ss[j] > s_stop - 0.3:
            continue
        side, _ = route.side_of(float(ss[j]), xy)
        out.append((float(ss[j]), side, not route.bends_between(ss[j] - 0.75, ss[j] + 0.75)))
    return out


def _crossings(route: Route, house: House) -> tuple[Crossing, ...]:
    out = []
    visits = route.visits
    found: dict[int, int | None] = {}
    for i in range(1, len(visits)):
        a, b, s_b = visits[i - 1].room, visits[i].room, visits[i].s0
        here = route.at(s_b)
        doors = [d for d in house.doors if set(d.rooms) == {a, b}]
        dist = [math.hypot(d.x - here[0], d.y - here[1]) for d in doors]
        found[i] = doors[int(np.argmin(dist))].id if doors and min(dist) <= DOOR_MATCH_M else None
    crossed = {d for d in found.values() if d is not None}
    for i in range(1, len(visits)):
        s_b, door_id = visits[i].s0, found[i]
        side = s_ref = ordinal = None
        if door_id is not None:
            door = house.doors[door_id]
            side, s_ref = _door_side(route, s_b, np.array([door.x, door.y]))
            if side in ("left", "right"):
                passed = _passed_doors(route, house, visits[i - 1], s_b, crossed)
                if all(clean for _, _, clean in passed):
                    ordinal = 1 + sum(1 for _, sd, _ in passed if sd == side)
        out.append(Crossing(i, s_b, door_id, side, s_ref, ordinal))
    return tuple(out)


def _passings(route: Route, house: House, ids: np.ndarray, cfg: InstructionConfig):
    out = []
    for f in house.furniture:
        mask = ids == f.room
        if not mask.any():
            continue
        d = rect_distance(route.points[mask], f.footprint)
        j = int(np.argmin(d))
        s = float(route.s[mask][j])
        if d[j] > cfg.landmark_max_m or not END_MARGIN_M <= s <= route.length - END_MARGIN_M:
            continue
        side, ang = route.side_of(s, np.array([f.x, f.y]))
        # A side holds only on a straight stretch and for a piece clearly off to one side.
        if route.bends_between(s - 0.75, s + 0.75) or not 30 <= abs(math.degrees(ang)) <= 150:
            side = None
        out.append(Passing(f.id, s, float(d[j]), side))
    return tuple(sorted(out, key=lambda p: p.s))


def analyse_route(house: House, path: np.ndarray, config: InstructionConfig) -> Route:
    """Read ``path`` ((N, 2) world xy, metres) through ``house`` into turns, room visits, door
    crossings, furniture passed and the goal's surroundings."""
    path = as_path(path)
    points, s = resample(path, config.resample_step)
    length = float(arc_lengths(path)[-1])
    simple, simple_s = _simplify(points, s, config.simplify_tolerance)
    ids = _room_ids(house, points)
    visits = _visits(ids, s)
    end = points[-1]
    goal = house.room(visits[-1].room)
    near = [
        (float(rect_distance(end[None], f.footprint)[0]), f.id)
        for f in house.furniture
        if f.room == goal.id
    ]
    doors = [
        d.id
        for d in house.doors
        if goal.id in d.rooms and math.hypot(d.x - end[0], d.y - end[1]) <= config.doorway_m
    ]
    w, h = goal.x1 - goal.x0, goal.y1 - goal.y0
    cx, cy = goal.center
    route = Route(
        path=path,
        points=points,
        s=s,
        length=length,
        simple=simple,
        simple_s=simple_s,
        turns=_turns(simple, simple_s, length, config),
        visits=visits,
        crossings=(),
        passings=(),
        stop_furniture=tuple(i for d, i in sorted(near) if d <= config.stop_near_m),
        stop_door=doors[0] if doors else None,
        stop_middle=abs(end[0] - cx) <= 0.2 * w and abs(end[1] - cy) <= 0.2 * h,
    )
    # Crossings and passings read sides off the route, so they are added once it exists.
    route = replace(route, crossings=_crossings(route, house))
    return replace(route, passings=_passings(route, house, ids, config))
