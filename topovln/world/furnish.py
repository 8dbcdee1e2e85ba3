"""Furniture placement: what each room type holds and where each piece may stand.

Pieces are placed one at a time, in a fixed order per room type (the bed before its nightstands,
the desk before its chair). A candidate pose is kept only if the piece lies inside the room, does
not overlap another piece, stays out of every door's clearance zone, and leaves the room's free
space (on the same lattice as :class:`~topovln.world.navgrid.NavGrid`, inflated by the agent's
radius) one connected region that reaches every door. A piece with no valid pose is left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from topovln.world.house import Door, Furniture, Room
from topovln.world.materials import HouseStyle
from topovln.world.navgrid import EIGHT, inflate, lattice_range, occupancy, rasterize

QUARTER = math.pi / 2
WALL_GAP = 0.02  # between a piece's back and the wall face
DOOR_JAMB = 0.1  # the clearance zone reaches this far past each side of a door
APPROACH = 0.35  # a door is reachable when the point this far into the room is
ROUNDS = 3  # size draws per piece; the last round uses the smallest size
CANDIDATES = 12  # about half the poses tried per round and placement

# category -> (width range, depth range, height range) in metres; see Furniture for the frame.
SIZES: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = {
    "bed": ((0.9, 1.8), (1.95, 2.1), (0.45, 0.6)),
    "nightstand": ((0.4, 0.55), (0.35, 0.45), (0.45, 0.6)),
    "wardrobe": ((1.0, 2.0), (0.55, 0.65), (1.9, 2.2)),
    "toilet": ((0.38, 0.44), (0.62, 0.72), (0.72, 0.8)),
    "sink": ((0.5, 0.8), (0.4, 0.5), (0.82, 0.9)),
    "bathtub": ((1.5, 1.8), (0.7, 0.8), (0.5, 0.6)),
    "shower": ((0.8, 1.0), (0.8, 1.0), (2.0, 2.1)),
    "fridge": ((0.6, 0.9), (0.65, 0.75), (1.7, 2.0)),
    "stove": ((0.6, 0.9), (0.6, 0.65), (0.88, 0.92)),
    "counter": ((1.2, 2.4), (0.6, 0.65), (0.88, 0.92)),
    "sofa": ((1.6, 2.4), (0.85, 1.0), (0.75, 0.9)),
    "tv": ((1.0, 1.8), (0.4, 0.5), (1.0, 1.3)),
    "coffee table": ((0.8, 1.2), (0.5, 0.7), (0.38, 0.46)),
    "pool table": ((2.2, 2.6), (1.2, 1.4), (0.78, 0.82)),
    "dining table": ((1.2, 2.0), (0.8, 1.0), (0.73, 0.77)),
    "chair": ((0.42, 0.5), (0.45, 0.52), (0.85, 0.95)),
    "desk": ((1.0, 1.6), (0.55, 0.75), (0.72, 0.76)),
    "bookshelf": ((0.8, 1.2), (0.3, 0.4), (1.6, 2.0)),
    "plant": ((0.3, 0.5), (0.3, 0.5), (0.6, 1.6)),
    "washing machine": ((0.6, 0.6), (0.6, 0.65), (0.85, 0.85)),
    "dryer": ((0.6, 0.6), (0.6, 0.65), (0.85, 0.85)),
    "armchair": ((0.75, 0.9), (0.75, 0.9), (0.8, 0.95)),
    "dresser": ((0.8, 1.4), (0.45, 0.55), (0.8, 1.0)),
    "cabinet": ((0.6, 1.2), (0.4, 0.55), (0.8, 1.9)),
}


@dataclass(frozen=True)
class Item:
    """One line of a room recipe.

    ``categories``: one is drawn at random (a bathtub or a shower). ``chance``: 1 means always
    attempted, otherwise the chance (times the furniture density) that it is attempted.
    ``place``: "wall" (back to a wall), "corner", "center", or relative to the last piece of
    category ``anchor``: "beside" (same wall, next to it), "front" (in front of it, facing the
    same way), "facing" (in front of it, facing it), "opposite" (against the wall it faces),
    "ends" (at either end, facing it), "around" (chairs on its long sides and ends). Without its
    anchor an item uses ``fallback`` or is skipped.
    """

    categories: tuple[str, ...]
    place: str
    chance: float = 1.0
    anchor: str | None = None
    fallback: str | None = None


def _i(
    cat: str,
    place: str,
    chance: float = 1.0,
    anchor: str | None = None,
    fallback: str | None = None,
) -> Item:
    return Item(tuple(cat.split("|")), place, chance, anchor, fallback)


RECIPES: dict[str, tuple[Item, ...]] = {
    "bedroom": (
        _i("bed", "wall"),
        _i("nightstand", "beside", 0.85, "bed"),
        _i("nightstand", "beside", 0.6, "bed"),
        _i("wardrobe", "wall", 0.9),
        _i("dresser", "wall", 0.5),
        _i("desk", "wall", 0.25),
        _i("chair", "facing", 1.0, "desk"),
        _i("armchair", "corner", 0.2),
        _i("plant", "corner", 0.3),
    ),
    "bathroom": (
        _i("toilet", "wall"),
        _i("sink", "wall"),
        _i("bathtub|shower", "corner"),
        _i("cabinet", "wall", 0.35),
        _i("plant", "corner", 0.15),
    ),
    "kitchen": (
        _i("counter", "wall"),
        _i("stove", "beside", 1.0, "counter", "wall"),
        _i("fridge", "wall"),
        _i("sink", "beside", 0.7, "counter", "wall"),
        _i("cabinet", "wall", 0.5),
        _i("dining table", "center", 0.35),
        _i("chair", "around", 1.0, "dining table"),
        _i("plant", "corner", 0.2),
    ),
    "living room": (
        _i("sofa", "wall"),
        _i("coffee table", "front", 0.9, "sofa"),
        _i("tv", "opposite", 0.9, "sofa", "wall"),
        _i("armchair", "ends", 0.6, "coffee table", "corner"),
        _i("armchair", "ends", 0.3, "coffee table", "corner"),
        _i("bookshelf", "wall", 0.5),
        _i("cabinet", "wall", 0.3),
        _i("plant", "corner", 0.6),
        _i("plant", "corner", 0.3),
    ),
    "dining room": (
        _i("dining table", "center"),
        _i("chair", "around", 1.0, "dining table"),
        _i("cabinet", "wall", 0.6),
        _i("plant", "corner", 0.5),
    ),
    "office": (
        _i("desk", "wall"),
        _i("chair", "facing", 1.0, "desk"),
        _i("bookshelf", "wall", 0.9),
        _i("bookshelf", "wall", 0.4),
        _i("cabinet", "wall", 0.5),
        _i("armchair", "corner", 0.3),
        _i("sofa", "wall", 0.15),
        _i("plant", "corner", 0.5),
    ),
    "hallway": (
        _i("plant", "corner", 0.5),
        _i("cabinet", "wall", 0.4),
        _i("bookshelf", "wall", 0.2),
    ),
    "laundry room": (
        _i("washing machine", "wall"),
        _i("dryer", "beside", 0.85, "washing machine", "wall"),
        _i("sink", "wall", 0.5),
        _i("cabinet", "wall", 0.5),
        _i("counter", "wall", 0.3),
    ),
    "game room": (
        _i("pool table", "center"),
        _i("sofa", "wall", 0.6),
        _i("armchair", "corner", 0.5),
        _i("tv", "wall", 0.5),
        _i("bookshelf", "wall", 0.4),
        _i("plant", "corner", 0.5),
    ),
}


@dataclass(frozen=True)
class Placed:
    category: str
    x: float
    y: float
    k: int  # quarter turns: the front faces world yaw (k + 1) * pi/2
    w: float
    d: float
    h: float

    @property
    def footprint(self) -> tuple[float, float, float, float]:
        hx, hy = (self.d / 2, self.w / 2) if self.k % 2 else (self.w / 2, self.d / 2)
        return (self.x - hx, self.y - hy, self.x + hx, self.y + hy)


def _front(k: int) -> tuple[int, int]:
    """Unit vector the front faces after ``k`` quarter turns: local +y rotated by k * 90 deg."""
    return ((0, 1), (-1, 0), (0, -1), (1, 0))[k % 4]


def _overlaps(a: tuple[float, ...], b: tuple[float, ...], tol: float = 1e-6) -> bool:
    return a[0] < b[2] - tol and b[0] < a[2] - tol and a[1] < b[3] - tol and b[1] < a[3] - tol


def door_zone(door: Door, clearance: float) -> tuple[float, float, float, float]:
    """The furniture-free rectangle around a door: ``clearance`` deep on both sides of the wall."""
    half = door.width / 2 + DOOR_JAMB
    if door.axis == "x":
        return (door.x - half, door.y - clearance, door.x + half, door.y + clearance)
    return (door.x - clearance, door.y - half, door.x + clearance, door.y + half)


class RoomFurnisher:
    """Places the furniture of one room, checking each candidate pose against the grid."""

    def __init__(
        self,
        room: Room,
        doors: list[Door],
        inside: np.ndarray,
        walls: np.ndarray,
        wall_thickness: float,
        clearance: float,
        cell: float,
        agent_radius: float,
    ) -> None:
        h = wall_thickness / 2
        self.room = room
        self.box = (room.x0 + h, room.y0 + h, room.x1 - h, room.y1 - h)  # interior
        self.zones = [door_zone(d, clearance) for d in doors]
        self.placed: list[Placed] = []
        self.cell, self.radius = cell, agent_radius
        pad = agent_radius + 2 * cell  # enough that the window's distances are exact
        kx0, kx1 = lattice_range(self.box[0] - pad, self.box[2] + pad, cell)
        ky0, ky1 = lattice_range(self.box[1] - pad, self.box[3] + pad, cell)
        self.k0 = (kx0, ky0)
        self.base = occupancy(inside, walls, self.k0, (ky1 - ky0, kx1 - kx0), cell)
        cx = (np.arange(kx0, kx1) + 0.5) * cell
        cy = (np.arange(ky0, ky1) + 0.5) * cell
        self.interior = ((cy[:, None] >= self.box[1]) & (cy[:, None] <= self.box[3])) & (
            (cx[None, :] >= self.box[0]) & (cx[None, :] <= self.box[2])
        )
        self.approach = []
        for d in doors:
            nx, ny = (0.0, 1.0) if d.axis == "x" else (1.0, 0.0)
            sign = 1.0 if room.contains(d.x + nx * APPROACH, d.y + ny * APPROACH) else -1.0
            px, py = d.x + sign * nx * APPROACH, d.y + sign * ny * APPROACH
            self.approach.append((math.floor(py / cell) - ky0, math.floor(px / cell) - kx0))
        self.occ = self.base.copy()

    # --- validity ----------------------------------------------------------------------------
    def _connected(self, occ: np.ndarray) -> bool:
        labels, n = ndimage.label(inflate(occ, self.cell, self.radius) & self.interior, EIGHT)
        return n == 1 and all(labels[i, j] == 1 for i, j in self.approach)

    def usable(self) -> bool:
        """Whether the empty room passes the check every piece must keep passing."""
        return self._connected(self.occ)

    def try_place(self, p: Placed) -> bool:
        fp = p.footprint
        b = self.box
        if fp[0] < b[0] - 1e-6 or fp[1] < b[1] - 1e-6 or fp[2] > b[2] + 1e-6 or fp[3] > b[3] + 1e-6:
            return False
        if any(_overlaps(fp, q.footprint) for q in self.placed):
            return False
        if any(_overlaps(fp, z) for z in self.zones):
            return False
        occ = self.occ.copy()
        rasterize(occ, np.asarray(fp), self.k0, self.cell)
        if not self._connected(occ):
            return False
        self.occ = occ
        self.placed.append(p)
        return True

    # --- candidate poses ---------------------------------------------------------------------
    def _against(self, side: int, along: float, w: float, d: float) -> tuple[float, float, int]:
        """Pose with the back to wall ``side`` (0 low-y, 1 high-x, 2 high-y, 3 low-x) and the
        centre ``along`` that wall."""
        x0, y0, x1, y1 = self.box
        off = WALL_GAP + d / 2
        return (
            (along, y0 + off, 0),
            (x1 - off, along, 1),
            (along, y1 - off, 2),
            (x0 + off, along, 3),
        )[side]

    def _wall_span(self, side: int) -> tuple[float, float]:
        x0, y0, x1, y1 = self.box
        return (x0, x1) if side % 2 == 0 else (y0, y1)

    def _random_poses(self, place: str, w: float, d: float, rng: np.random.Generator):
        if place == "center":
            # Near the middle, along the room's long axis first; then anywhere it fits.
            x0, y0, x1, y1 = self.box
            cx, cy = self.room.center
            long_x = (x1 - x0) >= (y1 - y0)
            for n in range(2 * CANDIDATES):
                k = (0 if long_x else 1) + (n >= CANDIDATES) * int(rng.integers(2))
                hx, hy = (d / 2, w / 2) if k % 2 else (w / 2, d / 2)
                if n < CANDIDATES:
                    yield cx + rng.uniform(-0.3, 0.3), cy + rng.uniform(-0.3, 0.3), k
                elif x1 - x0 >= 2 * hx and y1 - y0 >= 2 * hy:
                    yield rng.uniform(x0 + hx, x1 - hx), rng.uniform(y0 + hy, y1 - hy), k
            return
        # Against a wall: at its ends, just clear of each door zone, and at random places.
        spots = []
        for side in range(4):
            lo, hi = self._wall_span(side)
            lo, hi = lo + WALL_GAP + w / 2, hi - WALL_GAP - w / 2
            if lo > hi:
                continue
            along = [lo, hi]
            if place == "wall":
                axis = side % 2  # 0: the wall runs along x
                for z in self.zones:
                    along += [z[axis] - WALL_GAP - w / 2, z[axis + 2] + WALL_GAP + w / 2]
                along += list(rng.uniform(lo, hi, size=2))
            spots += [(side, a) for a in along if lo - 1e-9 <= a <= hi + 1e-9]
        for n in rng.permutation(len(spots))[: 2 * CANDIDATES]:
            yield self._against(*spots[n], w, d)

    def _anchored_poses(self, place: str, a: Placed, w: float, d: float, rng: np.random.Generator):
        fx, fy = _front(a.k)
        rx, ry = fy, -fx  # the anchor's right-hand side
        if place == "beside":
            for s in rng.permutation([-1, 1]):
                off = a.w / 2 + WALL_GAP + w / 2
                back = a.d / 2 - d / 2  # align the backs on the anchor's wall
                yield a.x + s * off * rx - back * fx, a.y + s * off * ry - back * fy, a.k
        elif place == "front":
            off = a.d / 2 + rng.uniform(0.35, 0.5) + d / 2
            yield a.x + off * fx, a.y + off * fy, a.k
        elif place == "facing":
            off = a.d / 2 + rng.uniform(0.05, 0.2) + d / 2
            yield a.x + off * fx, a.y + off * fy, (a.k + 2) % 4
        elif place == "opposite":
            side = (a.k + 2) % 4  # the wall the anchor faces
            along = a.x if side % 2 == 0 else a.y
            for jitter in (0.0, rng.uniform(-0.5, 0.5)):
                yield self._against(side, along + jitter, w, d)
        elif place == "ends":
            for s in rng.permutation([-1, 1]):
                off = a.w / 2 + rng.uniform(0.25, 0.4) + d / 2
                yield a.x + s * off * rx, a.y + s * off * ry, (a.k + (1 if s > 0 else 3)) % 4
        elif place == "around":
            for s in (-1, 1):  # long sides: chairs face the table across its depth
                n = max(1, int(a.w // 0.6))
                for t in (np.arange(n) - (n - 1) / 2) * (a.w / n):
                    off = a.d / 2 + 0.08 + d / 2
                    yield (
                        a.x + s * off * fx + t * rx,
                        a.y + s * off * fy + t * ry,
                        (a.k + (2 if s > 0 else 0)) % 4,
                    )
            for s in (-1, 1):  # the ends
                off = a.w / 2 + 0.08 + d / 2
                yield a.x + s * off * rx, a.y + s * off * ry, (a.k + (1 if s > 0 else 3)) % 4
        else:
            raise ValueError(f"unknown placement {place!r}")

    # --- one recipe item ---------------------------------------------------------------------
    def place_item(self, item: Item, rng: np.random.Generator) -> None:
        category = item.categories[int(rng.integers(len(item.categories)))]
        if item.anchor is None:
            self._place(category, item.place, None, rng)
            return
        anchor = next((p for p in reversed(self.placed) if p.category == item.anchor), None)
        if anchor is not None and self._place(category, item.place, anchor, rng):
            return
        if item.fallback is not None:
            self._place(category, item.fallback, None, rng)

    def _place(self, category: str, place: str, anchor: Placed | None, rng) -> bool:
        """Try poses of ``place`` for a few sizes; "around" keeps every pose that fits."""
        (w0, w1), (d0, d1), (h0, h1) = SIZES[category]
        for r in range(ROUNDS):
            small = r == ROUNDS - 1
            w = round(w0 if small else rng.uniform(w0, w1), 2)
            d = w if category == "plant" else round(d0 if small else rng.uniform(d0, d1), 2)
            h = round(rng.uniform(h0, h1), 2)
            poses = (
                self._random_poses(place, w, d, rng)
                if anchor is None
                else self._anchored_poses(place, anchor, w, d, rng)
            )
            placed_any = False
            for x, y, k in poses:
                p = Placed(category, round(float(x), 2), round(float(y), 2), int(k), w, d, h)
                if self.try_place(p):
                    placed_any = True
                    if place != "around":
                        return True
            if placed_any:
                return True
        return False


def essentials(room_type: str) -> list[tuple[str, ...]]:
    """The pieces a room of this type must hold: one of each tuple's categories."""
    return [i.categories for i in RECIPES[room_type] if i.chance >= 1.0 and i.anchor is None]


def furnish_room(
    room: Room,
    doors: list[Door],
    inside: np.ndarray,
    walls: np.ndarray,
    *,
    wall_thickness: float,
    clearance: float,
    cell: float,
    agent_radius: float,
    density: float,
    rng: np.random.Generator,
) -> list[Placed]:
    """Furniture for ``room`` following its type's recipe (see :data:`RECIPES`)."""
    f = RoomFurnisher(room, doors, inside, walls, wall_thickness, clearance, cell, agent_radius)
    if not f.usable():
        return []
    for item in RECIPES[room.type]:
        if item.chance >= 1.0 or rng.random() < item.chance * density:
            f.place_item(item, rng)
    return f.placed


def to_furniture(placed: list[Placed], room_id: int, first_id: int, style: HouseStyle, rng):
    """Furniture records for the pieces of one room, numbered from ``first_id``."""
    return [
        Furniture(
            id=first_id + n,
            category=p.category,
            room=room_id,
            x=p.x,
            y=p.y,
            yaw=round(p.k * QUARTER, 6),
            size=(p.w, p.d),
            height=p.h,
            material=style.furniture(room_id, p.category, rng),
        )
        for n, p in enumerate(placed)
    ]
