"""Procedural one-floor houses: rectangular rooms with types, doors, walls, furniture, materials.

The outline is a rectangle of 60-200 m^2 (by default). Large houses get a hallway spine with rooms
on both sides and an open block at one end; every house is then cut into rooms by recursive
guillotine splits on a 10 cm lattice. Room types follow simple rules (the largest room is the
living room, the kitchen opens onto it, the smallest room is a bathroom, ...), doors form a
spanning tree of the rooms that share enough wall (bathrooms and laundry rooms are leaves), plus a
few extra doors, and every room is furnished by its type's recipe (:mod:`topovln.world.furnish`)
while keeping its free space connected.

Example:
    >>> from topovln.world import generate_house
    >>> house = generate_house(seed=7)
    >>> {"bathroom", "bedroom", "kitchen", "living room"} <= {r.type for r in house.rooms}
    True
    >>> generate_house(seed=7).to_json() == house.to_json()
    True
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import networkx as nx
import numpy as np

from topovln.world.furnish import essentials, furnish_room, to_furniture
from topovln.world.house import Door, Furniture, House, Material, Room, WallSegment
from topovln.world.materials import EXTERIOR_WALL, HouseStyle
from topovln.world.navgrid import NavGrid, house_boxes

GRID = 0.1  # room corners lie on a 10 cm lattice, so shared walls compare exactly (as integers)
DOOR_STEP = 0.05  # door centres lie on a 5 cm lattice
GENERATOR_VERSION = 1
MAX_TRIES = 100  # layouts drawn per seed before giving up
LEAF_TYPES = ("bathroom", "laundry room")  # rooms that only one door should lead into
PUBLIC_TYPES = ("living room", "kitchen", "dining room", "hallway")

Rect = tuple[int, int, int, int]  # (x0, y0, x1, y1) in GRID units


@dataclass(frozen=True)
class HouseConfig:
    """Parameters of the house generator; lengths in metres, areas in square metres.

    Attributes:
        min_area, max_area: range of the total floor area (drawn uniformly; the outline's sides
            lie on a 10 cm lattice, so a range narrower than that is met only approximately).
        max_aspect: largest ratio of the outline's long side to its short side.
        room_area: typical room area; the room count is about the total area over this.
        min_room_side: shortest side any room may have.
        hallway_min_area: houses at least this large get a hallway spine.
        hallway_width_min, hallway_width_max: range of the hallway's width.
        door_width: width of every door gap.
        door_corner_margin: least distance from a door's edge to the end of its wall.
        door_clearance: depth, on both sides of a door, kept free of furniture.
        extra_door_prob: chance that two rooms already connected some other way still get a
            door where they share a wall (bathrooms and laundry rooms never do).
        wall_thickness: thickness of every wall.
        ceiling_height: height of walls and ceiling.
        furniture_density: multiplies the chance of each optional piece (0 = essentials only).
        agent_radius: radius of the agent whose free space furniture must keep connected.
        nav_cell: cell size of the grid that connectivity is checked on.
    """

    min_area: float = 60.0
    max_area: float = 200.0
    max_aspect: float = 1.8
    room_area: float = 16.0
    min_room_side: float = 2.4
    hallway_min_area: float = 90.0
    hallway_width_min: float = 1.2
    hallway_width_max: float = 1.6
    door_width: float = 0.9
    door_corner_margin: float = 0.3
    door_clearance: float = 1.0
    extra_door_prob: float = 0.3
    wall_thickness: float = 0.1
    ceiling_height: float = 2.6
    furniture_density: float = 1.0
    agent_radius: float = 0.18
    nav_cell: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"HouseConfig.{f.name} = {v!r}: expected a finite number")
        side = self.min_room_side
        checks = (
            ("min_area", self.min_area >= side**2, f">= min_room_side^2 = {side**2:g}"),
            ("max_area", self.max_area >= self.min_area, f">= min_area = {self.min_area:g}"),
            ("max_aspect", self.max_aspect >= 1.0, ">= 1"),
            ("room_area", self.room_area >= side**2, f">= min_room_side^2 = {side**2:g}"),
            (
                "min_room_side",
                side >= self.door_width + 2 * self.door_corner_margin,
                f">= door_width + 2 * door_corner_margin = "
                f"{self.door_width + 2 * self.door_corner_margin:g}",
            ),
            ("hallway_min_area", self.hallway_min_area >= 0, ">= 0"),
            (
                "hallway_width_min",
                self.hallway_width_min > 2 * self.agent_radius + self.wall_thickness,
                f"> 2 * agent_radius + wall_thickness = "
                f"{2 * self.agent_radius + self.wall_thickness:g}",
            ),
            (
                "hallway_width_max",
                self.hallway_width_max >= self.hallway_width_min,
                f">= hallway_width_min = {self.hallway_width_min:g}",
            ),
            (
                "door_width",
                self.door_width > 2 * self.agent_radius,
                f"> 2 * agent_radius = {2 * self.agent_radius:g}",
            ),
            ("door_corner_margin", self.door_corner_margin >= 0, ">= 0"),
            ("door_clearance", self.door_clearance >= 0, ">= 0"),
            ("extra_door_prob", 0.0 <= self.extra_door_prob <= 1.0, "in [0, 1]"),
            ("wall_thickness", 0.0 < self.wall_thickness <= 0.5, "in (0, 0.5]"),
            ("ceiling_height", self.ceiling_height >= 1.0, ">= 1"),
            ("furniture_density", 0.0 <= self.furniture_density <= 2.0, "in [0, 2]"),
            ("agent_radius", self.agent_radius >= 0, ">= 0"),
            ("nav_cell", 0.0 < self.nav_cell <= 0.25, "in (0, 0.25]"),
        )
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(
                    f"HouseConfig.{name} = {getattr(self, name)!r}: expected {allowed}"
                )


def _units(metres: float) -> int:
    return math.ceil(metres / GRID - 1e-9)


# --- layout --------------------------------------------------------------------------------------
def _outline(cfg: HouseConfig, rng: np.random.Generator) -> tuple[int, int]:
    """Width and height (GRID units) of a rectangle with area in [min_area, max_area]."""
    area = rng.uniform(cfg.min_area, cfg.max_area)
    aspect = rng.uniform(1.0, max(1.0, min(cfg.max_aspect, area / cfg.min_room_side**2)))
    w = max(round(math.sqrt(area * aspect) / GRID), _units(cfg.min_room_side))
    lo, hi = cfg.min_area / GRID**2, cfg.max_area / GRID**2
    h = min(max(round(area / GRID**2 / w), math.ceil(lo / w)), math.floor(hi / w))
    return w, max(h, _units(cfg.min_room_side))


def _split(
    zones: list[tuple[Rect, str]], n: int, side: int, rng: np.random.Generator
) -> list[Rect]:
    """Guillotine-split the zones (rect, axes it may be cut across: "x", "y" or "xy") until there
    are ``n`` rooms or none can be cut into two of at least ``side``."""
    zones = list(zones)
    while len(zones) < n:
        ext = [(r[2] - r[0], r[3] - r[1]) for r, _ in zones]
        cuttable = [
            k
            for k, (r, axes) in enumerate(zones)
            if ("x" in axes and ext[k][0] >= 2 * side) or ("y" in axes and ext[k][1] >= 2 * side)
        ]
        if not cuttable:
            break
        # Cut big rooms first, and long thin ones.
        weight = np.array(
            [float(ext[k][0] * ext[k][1]) ** 2 * (max(ext[k]) / min(ext[k])) ** 2 for k in cuttable]
        )
        k = cuttable[int(rng.choice(len(cuttable), p=weight / weight.sum()))]
        (x0, y0, x1, y1), axes = zones.pop(k)
        feasible = [a for a, e in zip("xy", ext[k], strict=True) if a in axes and e >= 2 * side]
        if len(feasible) == 2:  # usually cut across the long side, keeping rooms compact
            longer = "x" if ext[k][0] >= ext[k][1] else "y"
            axis = longer if rng.random() < 0.75 else ("y" if longer == "x" else "x")
        else:
            axis = feasible[0]
        length, other = (ext[k][0], ext[k][1]) if axis == "x" else (ext[k][1], ext[k][0])
        # Of a few random cuts, take the one whose worse part is least elongated.
        cuts = [
            min(max(round(length * rng.uniform(0.3, 0.7)), side), length - side) for _ in range(4)
        ]
        c = min(cuts, key=lambda c: max(_aspect(c, other), _aspect(length - c, other)))
        if axis == "x":
            parts = [((x0, y0, x0 + c, y1), axes), ((x0 + c, y0, x1, y1), axes)]
        else:
            parts = [((x0, y0, x1, y0 + c), axes), ((x0, y0 + c, x1, y1), axes)]
        zones[k:k] = parts
    return [r for r, _ in zones]


def _aspect(a: int, b: int) -> float:
    return max(a, b) / min(a, b)


def _layout(cfg: HouseConfig, rng: np.random.Generator) -> tuple[list[Rect], int | None]:
    """Room rectangles in GRID units and the index of the hallway (None without one)."""
    w, h = _outline(cfg, rng)
    side = _units(cfg.min_room_side)
    area = w * h * GRID**2
    n = int(np.clip(round(area / cfg.room_area), 1, 14))
    hw = _units(rng.uniform(cfg.hallway_width_min, cfg.hallway_width_max))
    if area >= cfg.hallway_min_area and h >= 2 * side + hw and w >= 3 * side:
        # An open block at x < xs; right of it a hallway along x with rooms on both sides.
        xs = min(max(round(w * rng.uniform(0.3, 0.45)), side), w - 2 * side)
        yh = int(rng.integers(side, h - hw - side + 1))
        zones = [((0, 0, xs, h), "xy"), ((xs, 0, w, yh), "x"), ((xs, yh + hw, w, h), "x")]
        rects = _split(zones, n - 1, side, rng) + [(xs, yh, w, yh + hw)]
        hallway: int | None = len(rects) - 1
    else:
        rects, hallway = _split([((0, 0, w, h), "xy")], n, side, rng), None
    # A random symmetry of the outline, so hallways and open blocks face every way.
    if rng.random() < 0.5:
        rects, w, h = [(y0, x0, y1, x1) for x0, y0, x1, y1 in rects], h, w
    if rng.random() < 0.5:
        rects = [(w - x1, y0, w - x0, y1) for x0, y0, x1, y1 in rects]
    if rng.random() < 0.5:
        rects = [(x0, h - y1, x1, h - y0) for x0, y0, x1, y1 in rects]
    order = sorted(range(len(rects)), key=lambda k: (rects[k][1], rects[k][0]))
    hallway = None if hallway is None else order.index(hallway)
    return [rects[k] for k in order], hallway


@dataclass(frozen=True)
class SharedWall:
    """Where rooms ``a`` < ``b`` share a wall: on the line ``coord`` (x for axis "y", y for axis
    "x"), from ``lo`` to ``hi`` along it; all in GRID units."""

    a: int
    b: int
    axis: str
    coord: int
    lo: int
    hi: int


def _shared_walls(rects: list[Rect]) -> list[SharedWall]:
    out = []
    for a, ra in enumerate(rects):
        for b in range(a + 1, len(rects)):
            rb = rects[b]
            for axis, (lo_k, hi_k) in (("y", (0, 2)), ("x", (1, 3))):
                # A wall along y lies on a line x = const (and the other way round).
                if ra[hi_k] == rb[lo_k] or rb[hi_k] == ra[lo_k]:
                    coord = ra[hi_k] if ra[hi_k] == rb[lo_k] else ra[lo_k]
                    o_lo, o_hi = (1, 3) if axis == "y" else (0, 2)
                    lo, hi = max(ra[o_lo], rb[o_lo]), min(ra[o_hi], rb[o_hi])
                    if hi > lo:
                        out.append(SharedWall(a, b, axis, coord, lo, hi))
    return out


# --- room types ----------------------------------------------------------------------------------
def _assign_types(
    rects: list[Rect],
    hallway: int | None,
    neighbours: dict[int, set[int]],
    rng: np.random.Generator,
) -> list[str]:
    area = [(r[2] - r[0]) * (r[3] - r[1]) * GRID**2 for r in rects]
    short = [min(r[2] - r[0], r[3] - r[1]) * GRID for r in rects]
    types: list[str | None] = [None] * len(rects)
    if hallway is not None:
        types[hallway] = "hallway"

    def left() -> list[int]:
        return [k for k, t in enumerate(types) if t is None]

    def take(rtype: str, pool: list[int], key) -> None:
        if pool:
            types[min(pool, key=key)] = rtype

    take("living room", left(), lambda k: (-area[k], k))
    living = types.index("living room")
    near = [k for k in left() if k in neighbours[living]]
    take("kitchen", near or left(), lambda k: (area[k] < 8.0, abs(area[k] - 11.0), k))
    graph = nx.Graph([(a, b) for a, ns in neighbours.items() for b in ns])
    graph.add_nodes_from(range(len(rects)))

    def leaf_ok(k: int) -> bool:
        """Whether room k can have a single door (the other rooms stay connected without it)."""
        leaves = {m for m, t in enumerate(types) if t in LEAF_TYPES} | {k}
        rest = graph.subgraph([m for m in graph if m not in leaves])
        return (
            rest.number_of_nodes() > 0
            and nx.is_connected(rest)
            and all(any(m not in leaves for m in graph[n]) for n in leaves)
        )

    take("bathroom", [k for k in left() if leaf_ok(k)] or left(), lambda k: (area[k], k))
    take("bedroom", left(), lambda k: (-area[k], k))
    for k in left():
        counts = {t: types.count(t) for t in set(types) if t is not None}
        public = any(types[m] in ("kitchen", "living room") for m in neighbours[k])
        leaf = leaf_ok(k)  # bathrooms and laundry rooms must not be passages
        weights = {
            "bedroom": 2.5 / counts.get("bedroom", 1) if area[k] >= 7.5 else 0.0,
            "office": 1.2 if counts.get("office", 0) == 0 else 0.3,
            "bathroom": 1.2
            if leaf and area[k] <= 10 and counts.get("bathroom", 0) < 1 + len(rects) // 6
            else 0.0,
            "laundry room": 1.5 if leaf and area[k] <= 12 and "laundry room" not in counts else 0.0,
            "dining room": 2.5 if public and area[k] >= 8 and "dining room" not in counts else 0.0,
            "game room": 1.5
            if area[k] >= 14 and short[k] >= 3.2 and "game room" not in counts
            else 0.0,
        }
        names = list(weights)
        p = np.array([weights[t] for t in names])
        types[k] = names[int(rng.choice(len(names), p=p / p.sum()))]
    return [str(t) for t in types]


# --- doors ---------------------------------------------------------------------------------------
def _edge_weight(ta: str, tb: str, rng: np.random.Generator) -> float:
    """Spanning-tree weight of a possible door: low for doors onto hallways and between public
    rooms, high between bedrooms."""
    w = rng.random()
    pair = {ta, tb}
    if "hallway" in pair:
        w -= 1.0
    if pair <= set(PUBLIC_TYPES):
        w -= 0.7
    elif "living room" in pair:
        w -= 0.4
    if pair == {"bedroom"}:
        w += 1.0
    return w


def _door_graph(
    types: list[str], walls: list[SharedWall], extra_prob: float, rng: np.random.Generator
) -> list[SharedWall] | None:
    """Shared walls that get a door, or None when the rooms cannot all be connected."""
    g = nx.Graph()
    g.add_nodes_from(range(len(types)))
    for s in walls:
        g.add_edge(s.a, s.b, weight=_edge_weight(types[s.a], types[s.b], rng), wall=s)
    if not nx.is_connected(g):
        return None
    leaves = [k for k, t in enumerate(types) if t in LEAF_TYPES]
    core = g.subgraph([k for k in g if k not in leaves])
    if (
        core.number_of_nodes()
        and nx.is_connected(core)
        and all(any(m not in leaves for m in g[k]) for k in leaves)
    ):
        tree = [(a, b) for a, b, _ in nx.minimum_spanning_edges(core, data=True)]
        for k in leaves:  # one door each, onto the best neighbour that is not a leaf
            tree.append(
                (k, min((m for m in g[k] if m not in leaves), key=lambda m: g[k][m]["weight"]))
            )
    else:
        tree = [(a, b) for a, b, _ in nx.minimum_spanning_edges(g, data=True)]
    chosen = {(min(e), max(e)) for e in tree}
    for a, b in sorted((min(e), max(e)) for e in g.edges):
        if (a, b) in chosen or types[a] in LEAF_TYPES or types[b] in LEAF_TYPES:
            continue
        if rng.random() < extra_prob:
            chosen.add((a, b))
    return [g[a][b]["wall"] for a, b in sorted(chosen)]


def _place_doors(
    shared: list[SharedWall], cfg: HouseConfig, rng: np.random.Generator
) -> list[Door]:
    doors = []
    for s in shared:
        half = cfg.door_width / 2 + cfg.door_corner_margin
        lo = math.ceil(round((s.lo * GRID + half) / DOOR_STEP, 6))
        hi = math.floor(round((s.hi * GRID - half) / DOOR_STEP, 6))
        # Doors near a corner leave long stretches of wall for furniture, as in real houses.
        u = rng.random()
        step = lo if u < 0.3 else hi if u < 0.6 else int(rng.integers(lo, hi + 1))
        along = round(step * DOOR_STEP, 3)
        line = round(s.coord * GRID, 3)
        x, y = (line, along) if s.axis == "y" else (along, line)
        doors.append(Door(len(doors), x, y, s.axis, round(cfg.door_width, 3), (s.a, s.b)))
    return doors


# --- walls ---------------------------------------------------------------------------------------
def _wall_boxes(rooms: list[Room], doors: list[Door], cfg: HouseConfig) -> list[WallSegment]:
    """Each room's half of each of its walls (in its wall material) with door gaps cut out, then
    the outer skin of the house."""
    t, hgt = cfg.wall_thickness, cfg.ceiling_height
    half = t / 2
    out = []
    for r in rooms:
        # (axis of the wall, line coordinate, span lo, span hi, inner side of the line: +1/-1)
        edges = (
            ("x", r.y0, r.x0, r.x1, 1),
            ("x", r.y1, r.x0, r.x1, -1),
            ("y", r.x0, r.y0, r.y1, 1),
            ("y", r.x1, r.y0, r.y1, -1),
        )
        for axis, line, lo, hi, inner in edges:
            gaps = sorted(
                (
                    (d.x if axis == "x" else d.y) - d.width / 2,
                    (d.x if axis == "x" else d.y) + d.width / 2,
                )
                for d in doors
                if r.id in d.rooms
                and d.axis == axis
                and math.isclose(d.y if axis == "x" else d.x, line)
            )
            starts = [lo] + [g[1] for g in gaps]
            ends = [g[0] for g in gaps] + [hi]
            centre = line + inner * half / 2
            for s, e in zip(starts, ends, strict=True):
                if e - s <= 1e-9:
                    continue
                mid, length = (s + e) / 2, e - s
                x, y, sx, sy = (
                    (mid, centre, length, half) if axis == "x" else (centre, mid, half, length)
                )
                out.append(_wall(x, y, sx, sy, hgt, r.wall, r.id))
    x0, y0 = min(r.x0 for r in rooms), min(r.y0 for r in rooms)
    x1, y1 = max(r.x1 for r in rooms), max(r.y1 for r in rooms)
    cx, cy, lx, ly = (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0 + t, y1 - y0 + t
    for x, y, sx, sy in (
        (cx, y0 - half / 2, lx, half),
        (cx, y1 + half / 2, lx, half),
        (x0 - half / 2, cy, half, ly),
        (x1 + half / 2, cy, half, ly),
    ):
        out.append(_wall(x, y, sx, sy, hgt, EXTERIOR_WALL, -1))
    return out


def _wall(
    x: float, y: float, sx: float, sy: float, h: float, material: Material, room: int
) -> WallSegment:
    return WallSegment(
        round(x, 3), round(y, 3), round(sx, 3), round(sy, 3), round(h, 3), material, room
    )


# --- furniture -----------------------------------------------------------------------------------
def _furnish(house: House, cfg: HouseConfig, style: HouseStyle, rng: np.random.Generator) -> House:
    inside, walls = house_boxes(house)
    pieces: list[Furniture] = []
    for room in house.rooms:
        doors = [d for d in house.doors if room.id in d.rooms]
        placed = furnish_room(
            room,
            doors,
            inside,
            walls,
            wall_thickness=cfg.wall_thickness,
            clearance=cfg.door_clearance,
            cell=cfg.nav_cell,
            agent_radius=cfg.agent_radius,
            density=cfg.furniture_density,
            rng=rng,
        )
        pieces += to_furniture(placed, room.id, len(pieces), style, rng)
    return _keep_connected(replace(house, furniture=tuple(pieces)), cfg)


def _keep_connected(house: House, cfg: HouseConfig) -> House:
    """Drop the last piece of every room whose free space is not all in the house's largest
    connected free region, until none is left (the per-room checks make this a safety net)."""
    while True:
        grid = NavGrid.from_house(house, cfg.nav_cell, cfg.agent_radius)
        stray = grid.to_world(np.argwhere(grid.component_labels > 1))
        bad = {r.id for xy in stray if (r := house.room_at(*xy)) is not None}
        bad |= {r.id for r in house.rooms if not _reached(grid, r, house.wall_thickness)}
        if not bad:
            if len(stray):
                raise RuntimeError(f"house seed {house.seed}: free space outside rooms is cut off")
            return house
        drop = {max((f.id for f in house.furniture if f.room == r), default=-1) for r in bad}
        if drop == {-1}:
            raise RuntimeError(
                f"house seed {house.seed}: rooms {sorted(bad)} unreachable when empty"
            )
        kept = [f for f in house.furniture if f.id not in drop]
        house = replace(house, furniture=tuple(replace(f, id=n) for n, f in enumerate(kept)))


def _reached(grid: NavGrid, room: Room, wall_thickness: float) -> bool:
    """Whether the room's interior holds a cell of the largest free component."""
    h = wall_thickness / 2
    (i0, j0), (i1, j1) = grid.to_cell(
        np.array([[room.x0 + h, room.y0 + h], [room.x1 - h, room.y1 - h]])
    )
    return bool((grid.component_labels[i0 : i1 + 1, j0 : j1 + 1] == 1).any())


# --- the house -----------------------------------------------------------------------------------
def generate_house(seed: int, config: HouseConfig | None = None) -> House:
    """Generate the house for ``seed`` (a non-negative int); the same seed and config always give
    the same house, byte for byte in ``to_json()``.

    Example:
        >>> house = generate_house(3)
        >>> 60 <= house.area <= 200
        True
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"house seed must be a non-negative integer, got {seed!r}")
    cfg = HouseConfig() if config is None else config
    if not isinstance(cfg, HouseConfig):
        raise ValueError(f"config must be a HouseConfig, got {type(cfg).__name__}")
    rng = np.random.default_rng(int(seed))
    # A layout whose rooms cannot all be connected, or where a room's essential furniture does
    # not fit around its doors, is drawn again (from the same generator, so still deterministic).
    for _ in range(MAX_TRIES):
        house = _attempt(int(seed), cfg, rng)
        if house is not None:
            return house
    raise RuntimeError(f"house seed {seed}: no complete house in {MAX_TRIES} layouts")


def _attempt(seed: int, cfg: HouseConfig, rng: np.random.Generator) -> House | None:
    rects, hallway = _layout(cfg, rng)
    door_min = _units(cfg.door_width + 2 * cfg.door_corner_margin)
    shared = [s for s in _shared_walls(rects) if s.hi - s.lo >= door_min]
    neighbours: dict[int, set[int]] = {k: set() for k in range(len(rects))}
    for s in shared:
        neighbours[s.a].add(s.b)
        neighbours[s.b].add(s.a)
    types = _assign_types(rects, hallway, neighbours, rng)
    with_doors = _door_graph(types, shared, cfg.extra_door_prob, rng)
    if with_doors is None:
        return None
    style = HouseStyle(rng)
    rooms = [
        Room(
            k,
            t,
            round(r[0] * GRID, 3),
            round(r[1] * GRID, 3),
            round(r[2] * GRID, 3),
            round(r[3] * GRID, 3),
            style.floor(t, rng),
            style.wall(t, rng),
        )
        for k, (r, t) in enumerate(zip(rects, types, strict=True))
    ]
    doors = _place_doors(with_doors, cfg, rng)
    bare = House(
        seed=seed,
        config=asdict(cfg),
        rooms=tuple(rooms),
        doors=tuple(doors),
        furniture=(),
        walls=tuple(_wall_boxes(rooms, doors, cfg)),
        ceiling_height=cfg.ceiling_height,
        wall_thickness=cfg.wall_thickness,
        meta={"generator": "topovln.world.generator", "version": GENERATOR_VERSION},
    )
    house = _furnish(bare, cfg, style, rng)
    for r in house.rooms:
        present = {f.category for f in house.furniture if f.room == r.id}
        if any(not set(options) & present for options in essentials(r.type)):
            return None
    return house
