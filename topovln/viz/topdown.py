"""Top-down plan of a house: rooms coloured and named by type, walls, doors, labelled furniture,
an optional navigation-grid overlay, a legend and a scale bar (OpenCV drawing, BGR images).

:class:`TopDownCanvas` holds the world-to-pixel transform, so trajectories, graphs and paths can
be drawn on the same plan afterwards.

Example:
    >>> import cv2
    >>> from topovln.world import generate_house
    >>> house = generate_house(seed=3)
    >>> canvas = TopDownCanvas.for_house(house)
    >>> img = draw_house(house, canvas=canvas)
    >>> canvas.polyline(img, [r.center for r in house.rooms], (0, 0, 255))
    >>> img.shape == (canvas.height, canvas.width, 3)
    True
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from topovln.world.house import House
from topovln.world.navgrid import NavGrid

FONT = cv2.FONT_HERSHEY_SIMPLEX
MARGIN = 24  # pixels around the plan
TITLE_H = 30  # pixels above the plan
FOOTER_H = 36  # pixels below the plan, for the scale bar
LEGEND_W = 190  # pixels right of the plan

BACKGROUND = (255, 255, 255)
WALL = (45, 45, 45)
DOOR = (0, 140, 255)
TEXT = (20, 20, 20)
BLOCKED = (60, 60, 160)  # shade of cells the agent's centre cannot reach
FLOOR = (225, 225, 225)  # navigable floor of a scene without room labels (a mesh file)

# Room fill colours (BGR), one per type.
ROOM_COLOURS: dict[str, tuple[int, int, int]] = {
    "bedroom": (240, 205, 170),
    "bathroom": (230, 230, 160),
    "kitchen": (150, 215, 250),
    "living room": (165, 230, 185),
    "dining room": (165, 190, 245),
    "office": (235, 190, 215),
    "hallway": (222, 222, 222),
    "laundry room": (215, 200, 240),
    "game room": (140, 175, 205),
}

# Short furniture labels; the second is used when the first does not fit.
LABELS: dict[str, tuple[str, str]] = {
    "bed": ("bed", "bd"),
    "nightstand": ("nstand", "ns"),
    "wardrobe": ("wardrobe", "wr"),
    "toilet": ("WC", "WC"),
    "sink": ("sink", "sk"),
    "bathtub": ("bathtub", "tub"),
    "fridge": ("fridge", "fr"),
    "stove": ("stove", "st"),
    "counter": ("counter", "cn"),
    "sofa": ("sofa", "sf"),
    "tv": ("TV", "TV"),
    "coffee table": ("c.table", "cf"),
    "pool table": ("pool table", "pool"),
    "dining table": ("table", "tb"),
    "chair": ("chair", "ch"),
    "desk": ("desk", "dk"),
    "bookshelf": ("shelf", "sh"),
    "plant": ("plant", "pl"),
    "washing machine": ("washer", "wm"),
    "dryer": ("dryer", "dr"),
    "armchair": ("armchair", "ac"),
    "dresser": ("dresser", "ds"),
    "shower": ("shower", "sw"),
    "cabinet": ("cabinet", "cb"),
}


@dataclass(frozen=True)
class TopDownCanvas:
    """The pixel frame of a plan: world (x0, y1) maps to pixel (MARGIN, TITLE_H + MARGIN), x grows
    to the right and world y grows upwards (so image rows run the other way)."""

    x0: float
    y0: float
    x1: float
    y1: float
    px_per_m: float = 40.0
    legend_h: int = 0  # pixels the legend needs; the image is at least this tall

    @classmethod
    def for_house(cls, house: House, px_per_m: float = 40.0) -> TopDownCanvas:
        if not px_per_m > 0:
            raise ValueError(f"px_per_m must be > 0, got {px_per_m}")
        x0, y0, x1, y1 = house.bounds
        t = house.wall_thickness
        return cls(x0 - t, y0 - t, x1 + t, y1 + t, float(px_per_m), _legend_height(house))

    @property
    def plan_size(self) -> tuple[int, int]:
        """(width, height) of the plan area in pixels."""
        return (
            int(np.ceil((self.x1 - self.x0) * self.px_per_m)),
            int(np.ceil((self.y1 - self.y0) * self.px_per_m)),
        )

    @property
    def width(self) -> int:
        return self.plan_size[0] + 2 * MARGIN + LEGEND_W

    @property
    def height(self) -> int:
        return self.body_height + 2 * MARGIN + TITLE_H + FOOTER_H

    @property
    def body_height(self) -> int:
        """Height of the plan or the legend, whichever is taller."""
        return max(self.plan_size[1], self.legend_h)

    def world_to_px(self, xy: np.ndarray) -> np.ndarray:
        """Pixel (column, row) of world points, int32 of shape (..., 2)."""
        xy = np.asarray(xy, dtype=float)
        col = MARGIN + (xy[..., 0] - self.x0) * self.px_per_m
        row = TITLE_H + MARGIN + (self.y1 - xy[..., 1]) * self.px_per_m
        return np.rint(np.stack([col, row], axis=-1)).astype(np.int32)

    def blank(self) -> np.ndarray:
        return np.full((self.height, self.width, 3), BACKGROUND, dtype=np.uint8)

    def box(
        self, img: np.ndarray, x0: float, y0: float, x1: float, y1: float, colour, thickness=-1
    ):
        """Draw the world rectangle (x0, y0)-(x1, y1); ``thickness`` -1 fills it."""
        (c0, r1), (c1, r0) = self.world_to_px(np.array([[x0, y0], [x1, y1]]))
        cv2.rectangle(img, (int(c0), int(r0)), (int(c1), int(r1)), colour, thickness, cv2.LINE_AA)

    def polyline(self, img: np.ndarray, xy, colour, thickness: int = 2) -> None:
        """Draw a world polyline (N, 2) in place."""
        pts = self.world_to_px(np.asarray(xy, dtype=float).reshape(-1, 2))
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, colour, thickness, cv2.LINE_AA)

    def point(self, img: np.ndarray, xy, colour, radius: int = 4) -> None:
        """Draw a filled dot at world point ``xy`` in place."""
        c, r = self.world_to_px(np.asarray(xy, dtype=float))
        cv2.circle(img, (int(c), int(r)), radius, colour, -1, cv2.LINE_AA)


def _text_fits(text: str, scale: float, w: int, h: int) -> bool:
    (tw, th), base = cv2.getTextSize(text, FONT, scale, 1)
    return tw + 2 <= w and th + base <= h


def _put_centered(img: np.ndarray, text: str, cx: int, cy: int, scale: float, colour) -> None:
    (tw, th), _ = cv2.getTextSize(text, FONT, scale, 1)
    cv2.putText(img, text, (cx - tw // 2, cy + th // 2), FONT, scale, colour, 1, cv2.LINE_AA)


def _put_vertical(img: np.ndarray, text: str, cx: int, cy: int, scale: float, colour) -> None:
    """Text turned 90 degrees (reading upwards), centred on (cx, cy)."""
    (tw, th), base = cv2.getTextSize(text, FONT, scale, 1)
    patch = np.zeros((th + base + 2, tw + 2), np.uint8)
    cv2.putText(patch, text, (1, th + 1), FONT, scale, 255, 1, cv2.LINE_AA)
    patch = cv2.rotate(patch, cv2.ROTATE_90_COUNTERCLOCKWISE)
    ph, pw = patch.shape
    r0, c0 = cy - ph // 2, cx - pw // 2
    if r0 < 0 or c0 < 0 or r0 + ph > img.shape[0] or c0 + pw > img.shape[1]:
        return
    alpha = (patch.astype(np.float32) / 255.0)[..., None]
    region = img[r0 : r0 + ph, c0 : c0 + pw].astype(np.float32)
    img[r0 : r0 + ph, c0 : c0 + pw] = (region * (1 - alpha) + np.array(colour) * alpha).astype(
        np.uint8
    )


def _ink_for(bgr) -> tuple[int, int, int]:
    """Black or white, whichever reads better on ``bgr``."""
    b, g, r = bgr
    return (0, 0, 0) if 0.114 * b + 0.587 * g + 0.299 * r > 110 else (255, 255, 255)


def _furniture_label(img: np.ndarray, canvas: TopDownCanvas, f, fill) -> None:
    x0, y0, x1, y1 = f.footprint
    (c0, r1), (c1, r0) = canvas.world_to_px(np.array([[x0, y0], [x1, y1]]))
    w, h = int(c1 - c0), int(r1 - r0)
    cx, cy = int(c0 + c1) // 2, int(r0 + r1) // 2
    ink = _ink_for(fill)
    for text in LABELS[f.category]:
        for scale in (0.38, 0.32):
            if _text_fits(text, scale, w, h):
                _put_centered(img, text, cx, cy, scale, ink)
                return
            if h > w and _text_fits(text, scale, h, w):
                _put_vertical(img, text, cx, cy, scale, ink)
                return


def _room_label_spot(canvas: TopDownCanvas, room, size, obstacles, half: float) -> tuple[int, int]:
    """Centre pixel of the label box nearest the room centre that avoids furniture."""
    tw, th = size
    (c0, r1), (c1, r0) = canvas.world_to_px(
        np.array([[room.x0 + half, room.y0 + half], [room.x1 - half, room.y1 - half]])
    )
    centre = np.array([(c0 + c1) / 2, (r0 + r1) / 2])
    best, best_d = (int(centre[0]), int(centre[1])), np.inf
    for cy in np.arange(r0 + th / 2 + 3, r1 - th / 2 - 2, 4):
        for cx in np.arange(c0 + tw / 2 + 3, c1 - tw / 2 - 2, 4):
            lx0, ly0, lx1, ly1 = cx - tw / 2 - 2, cy - th / 2 - 2, cx + tw / 2 + 2, cy + th / 2 + 2
            if any(lx0 < o[2] and o[0] < lx1 and ly0 < o[3] and o[1] < ly1 for o in obstacles):
                continue
            d = np.hypot(cx - centre[0], cy - centre[1])
            if d < best_d:
                best, best_d = (int(cx), int(cy)), d
    return best


def _navgrid_overlay(img: np.ndarray, canvas: TopDownCanvas, grid: NavGrid, house: House) -> None:
    """Shade the cells inside rooms where the agent's centre may not be."""
    s = canvas.px_per_m
    ox, oy = canvas.world_to_px(np.array(grid.origin)).astype(float)
    # Affine map from grid (column j, row i) to image pixels; world y up means rows flip.
    m = np.array([[grid.cell * s, 0.0, ox], [0.0, -grid.cell * s, oy]])
    blocked = cv2.warpAffine(
        (~grid.free).astype(np.uint8), m, (img.shape[1], img.shape[0]), flags=cv2.INTER_NEAREST
    ).astype(bool)
    inside = np.zeros(img.shape[:2], dtype=np.uint8)
    for r in house.rooms:
        (c0, r1), (c1, r0) = canvas.world_to_px(np.array([[r.x0, r.y0], [r.x1, r.y1]]))
        inside[r0 : r1 + 1, c0 : c1 + 1] = 1
    mask = blocked & inside.astype(bool)
    img[mask] = (0.55 * img[mask] + 0.45 * np.array(BLOCKED)).astype(np.uint8)


def _floor(img: np.ndarray, canvas: TopDownCanvas, grid: NavGrid) -> None:
    """Paint the grid's free cells in ``FLOOR`` (the plan of a scene without rooms)."""
    s = canvas.px_per_m
    ox, oy = canvas.world_to_px(np.array(grid.origin)).astype(float)
    m = np.array([[grid.cell * s, 0.0, ox], [0.0, -grid.cell * s, oy]])
    free = cv2.warpAffine(
        grid.free.astype(np.uint8), m, (img.shape[1], img.shape[0]), flags=cv2.INTER_NEAREST
    ).astype(bool)
    img[free] = FLOOR


def _legend_height(house: House) -> int:
    """Pixels :func:`_legend` uses (keep the two in step)."""
    types = len({r.type for r in house.rooms})
    cats = len({f.category for f in house.furniture})
    return 14 + 18 * types + 6 + 18 + 18 + 10 + 16 + 14 * cats


def _legend(img: np.ndarray, canvas: TopDownCanvas, house: House, navgrid: bool) -> None:
    x = canvas.plan_size[0] + 2 * MARGIN
    y = TITLE_H + MARGIN
    cv2.putText(img, "rooms", (x, y + 4), FONT, 0.45, TEXT, 1, cv2.LINE_AA)
    y += 14
    present = [t for t in ROOM_COLOURS if any(r.type == t for r in house.rooms)]
    for t in present:
        cv2.rectangle(img, (x, y), (x + 16, y + 12), ROOM_COLOURS[t], -1)
        cv2.rectangle(img, (x, y), (x + 16, y + 12), WALL, 1)
        cv2.putText(img, t, (x + 24, y + 11), FONT, 0.42, TEXT, 1, cv2.LINE_AA)
        y += 18
    y += 6
    cv2.line(img, (x, y + 6), (x + 16, y + 6), DOOR, 4)
    cv2.putText(img, "door", (x + 24, y + 11), FONT, 0.42, TEXT, 1, cv2.LINE_AA)
    y += 18
    if navgrid:
        cv2.rectangle(img, (x, y), (x + 16, y + 12), BLOCKED, -1)
        cv2.putText(img, "not navigable", (x + 24, y + 11), FONT, 0.42, TEXT, 1, cv2.LINE_AA)
        y += 18
    y += 10
    cv2.putText(img, "furniture", (x, y + 4), FONT, 0.45, TEXT, 1, cv2.LINE_AA)
    y += 16
    cats = sorted({f.category for f in house.furniture})
    for c in cats:
        cv2.putText(img, LABELS[c][1], (x, y + 8), FONT, 0.36, TEXT, 1, cv2.LINE_AA)
        cv2.putText(img, c, (x + 34, y + 8), FONT, 0.36, TEXT, 1, cv2.LINE_AA)
        y += 14


def _scale_bar(img: np.ndarray, canvas: TopDownCanvas) -> None:
    metres = 1 if canvas.plan_size[0] < 4 * canvas.px_per_m else 2
    x = MARGIN
    y = TITLE_H + 2 * MARGIN + canvas.body_height + 8
    length = int(round(metres * canvas.px_per_m))
    cv2.rectangle(img, (x, y), (x + length, y + 5), TEXT, -1)
    for k in range(metres + 1):
        tx = x + int(round(k * canvas.px_per_m))
        cv2.line(img, (tx, y - 3), (tx, y + 5), TEXT, 1)
    cv2.putText(img, f"{metres} m", (x + length + 8, y + 7), FONT, 0.42, TEXT, 1, cv2.LINE_AA)


def draw_house(
    house: House,
    px_per_m: float = 40.0,
    navgrid: NavGrid | None = None,
    canvas: TopDownCanvas | None = None,
) -> np.ndarray:
    """The plan of ``house`` as a uint8 BGR image; with ``navgrid``, cells the agent's centre
    cannot reach are shaded. ``canvas`` (default ``TopDownCanvas.for_house(house, px_per_m)``)
    fixes the pixel frame, for drawing more on the result."""
    canvas = TopDownCanvas.for_house(house, px_per_m) if canvas is None else canvas
    img = canvas.blank()
    if not house.rooms:  # a mesh scene: its navigable floor is the plan
        _floor(img, canvas, NavGrid.from_scene(house) if navgrid is None else navgrid)
    half = house.wall_thickness / 2
    for r in house.rooms:
        canvas.box(img, r.x0, r.y0, r.x1, r.y1, ROOM_COLOURS[r.type])
    if navgrid is not None:
        _navgrid_overlay(img, canvas, navgrid, house)
    boxes = []
    for f in house.furniture:
        fill = tuple(int(255 * c) for c in reversed(f.material.rgb))
        canvas.box(img, *f.footprint, fill)
        canvas.box(img, *f.footprint, (70, 70, 70), 1)
        (c0, r1), (c1, r0) = canvas.world_to_px(np.array([f.footprint[:2], f.footprint[2:]]))
        boxes.append((int(c0), int(r0), int(c1), int(r1)))
        _furniture_label(img, canvas, f, fill)
    for w in house.walls:
        canvas.box(img, w.x - w.sx / 2, w.y - w.sy / 2, w.x + w.sx / 2, w.y + w.sy / 2, WALL)
    for d in house.doors:
        along, across = d.width / 2, max(house.wall_thickness, 3 / canvas.px_per_m) / 2 + 0.02
        hx, hy = (along, across) if d.axis == "x" else (across, along)
        canvas.box(img, d.x - hx, d.y - hy, d.x + hx, d.y + hy, DOOR)
    for r in house.rooms:
        scale = 0.5
        (tw, th), base = cv2.getTextSize(r.type, FONT, scale, 1)
        cx, cy = _room_label_spot(canvas, r, (tw, th + base), boxes, half)
        cv2.rectangle(
            img,
            (cx - tw // 2 - 3, cy - th // 2 - 4),
            (cx + tw // 2 + 3, cy + th // 2 + 4),
            (255, 255, 255),
            -1,
        )
        _put_centered(img, r.type, cx, cy, scale, TEXT)
    if house.rooms:
        title = f"house seed {house.seed}: {house.area:.1f} m^2, {len(house.rooms)} rooms"
    else:
        title = f"{house.name}: floor {house.area:.1f} m^2 (grey: navigable)"
    cv2.putText(img, title, (MARGIN, TITLE_H - 6), FONT, 0.55, TEXT, 1, cv2.LINE_AA)
    _legend(img, canvas, house, navgrid is not None)
    _scale_bar(img, canvas)
    return img
