"""Furniture shapes: every category as a small composition of boxes, cylinders and spheres.

Parts are laid out in the piece's local frame: origin at the footprint centre on the floor,
``x`` across ``size[0]``, ``y`` across ``size[1]``, ``z`` up; the front faces local ``+y`` (the
scene rotates the piece by its yaw). Every part stays inside the footprint and between the floor
and ``height``, so what the camera sees matches the footprint the navigation grid blocks. Shapes
are distinct per category so that a learned encoder (and a person looking at a panorama) can tell
them apart.

Example:
    >>> parts = furniture_parts("dining table", 1.6, 0.9, 0.75, (0.5, 0.3, 0.2))
    >>> len(parts), sorted({p.shape for p in parts})
    (5, ['box'])
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from topovln.world.house import FURNITURE_CATEGORIES

RGB = tuple[float, float, float]

WHITE: RGB = (0.92, 0.92, 0.9)
PORCELAIN: RGB = (0.95, 0.95, 0.97)
BLACK: RGB = (0.05, 0.05, 0.06)
STEEL: RGB = (0.62, 0.64, 0.66)
WOOD: RGB = (0.42, 0.28, 0.18)
TERRACOTTA: RGB = (0.72, 0.36, 0.2)
WATER: RGB = (0.55, 0.75, 0.9)
SCREEN: RGB = (0.08, 0.1, 0.16)
BOOK_COLOURS: tuple[RGB, ...] = (
    (0.6, 0.1, 0.1),
    (0.1, 0.25, 0.55),
    (0.85, 0.75, 0.3),
    (0.2, 0.45, 0.25),
    (0.9, 0.9, 0.85),
)


@dataclass(frozen=True)
class Part:
    """One primitive in a piece's local frame.

    ``shape``: "box" (``size`` = half extents x, y, z), "cylinder" (``size`` = radius,
    half length; the axis is local ``axis``, "z" or "y") or "sphere" (``size`` = (radius,)).
    """

    shape: str
    centre: tuple[float, float, float]
    size: tuple[float, ...]
    rgb: RGB
    axis: str = "z"


def shade(rgb: RGB, factor: float) -> RGB:
    """``rgb`` scaled by ``factor`` (darker below 1, lighter above), clipped to [0, 1]."""
    return tuple(min(1.0, max(0.0, c * factor)) for c in rgb)  # type: ignore[return-value]


def box(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, rgb: RGB) -> Part:
    """Box spanning the given extents."""
    return Part(
        "box",
        ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2),
        ((x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2),
        rgb,
    )


def vcyl(x: float, y: float, z0: float, z1: float, r: float, rgb: RGB) -> Part:
    """Vertical cylinder from z0 to z1."""
    return Part("cylinder", (x, y, (z0 + z1) / 2), (r, (z1 - z0) / 2), rgb, "z")


def ycyl(x: float, y0: float, y1: float, z: float, r: float, rgb: RGB) -> Part:
    """Cylinder along local y (a round door or a knob on a front face)."""
    return Part("cylinder", (x, (y0 + y1) / 2, z), (r, (y1 - y0) / 2), rgb, "y")


def sphere(x: float, y: float, z: float, r: float, rgb: RGB) -> Part:
    return Part("sphere", (x, y, z), (r,), rgb)


def _legs(hx: float, hy: float, z1: float, t: float, rgb: RGB) -> list[Part]:
    """Four square legs of side ``t`` inset in the corners of [-hx, hx] x [-hy, hy]."""
    centres = [(sx * (hx - t / 2), sy * (hy - t / 2)) for sx in (-1, 1) for sy in (-1, 1)]
    return [box(x - t / 2, x + t / 2, y - t / 2, y + t / 2, 0.0, z1, rgb) for x, y in centres]


def _table(hx: float, hy: float, h: float, c: RGB, top_t: float = 0.04) -> list[Part]:
    leg = min(0.06, hx / 4, hy / 4)
    return [box(-hx, hx, -hy, hy, h - top_t, h, c), *_legs(hx, hy, h - top_t, leg, shade(c, 0.8))]


def _bed(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    top = 0.55 * h
    pillow_w = 0.35 * hx if hx > 0.6 else 0.7 * hx
    pillows = [-0.5 * hx, 0.5 * hx] if hx > 0.6 else [0.0]
    return [
        box(-hx, hx, -hy, hy, 0.0, 0.3 * h, c),  # frame
        box(-hx + 0.03, hx - 0.03, -hy + 0.08, hy - 0.03, 0.3 * h, top, WHITE),  # mattress
        box(-hx, hx, -hy, -hy + 0.08, 0.0, h, shade(c, 0.75)),  # headboard at the back
        box(-hx + 0.02, hx - 0.02, -hy + 0.55 * hy, hy - 0.01, top, top + 0.03, shade(c, 1.6)),
        *[
            box(
                px - pillow_w,
                px + pillow_w,
                -hy + 0.1,
                -hy + 0.1 + 0.3 * hy,
                top,
                top + 0.08,
                PORCELAIN,
            )
            for px in pillows
        ],
    ]


def _nightstand(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    return [
        box(-hx, hx, -hy, hy - 0.01, 0.0, h, c),
        box(-hx + 0.03, hx - 0.03, hy - 0.01, hy, 0.5 * h, 0.9 * h, shade(c, 0.7)),  # drawer
        ycyl(0.0, hy - 0.01, hy, 0.7 * h, 0.015, STEEL),
    ]


def _wardrobe(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    return [
        box(-hx, hx, -hy, hy - 0.02, 0.0, h - 0.05, c),
        box(-hx, hx, -hy, hy, h - 0.05, h, shade(c, 0.7)),  # cornice
        box(-0.01, 0.01, hy - 0.02, hy, 0.05, h - 0.05, shade(c, 0.5)),  # door gap
        vcyl(-0.06, hy - 0.012, 0.45 * h, 0.6 * h, 0.01, STEEL),
        vcyl(0.06, hy - 0.012, 0.45 * h, 0.6 * h, 0.01, STEEL),
    ]


def _toilet(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    r = min(hx, 0.55 * hy)
    bowl_y = hy - r
    return [
        box(-hx, hx, -hy, -hy + 0.35 * hy, 0.0, h, c),  # tank
        vcyl(0.0, bowl_y, 0.0, 0.5 * h, 0.75 * r, c),  # pedestal
        vcyl(0.0, bowl_y, 0.5 * h, 0.55 * h, r, shade(c, 0.9)),  # seat
    ]


def _sink(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    return [
        box(-hx, hx, -hy, hy, 0.0, 0.85 * h, shade(c, 0.8)),  # vanity
        box(-hx, hx, -hy, hy, 0.85 * h, h - 0.01, PORCELAIN),  # top
        vcyl(0.0, 0.0, h - 0.01, h, 0.6 * min(hx, hy), shade(WATER, 0.6)),  # basin
    ]


def _bathtub(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    t = 0.06
    return [
        box(-hx, hx, -hy, hy, 0.0, 0.3 * h, c),  # floor of the tub
        box(-hx, -hx + t, -hy, hy, 0.0, h, c),
        box(hx - t, hx, -hy, hy, 0.0, h, c),
        box(-hx, hx, -hy, -hy + t, 0.0, h, c),
        box(-hx, hx, hy - t, hy, 0.0, h, c),
        box(-hx + t, hx - t, -hy + t, hy - t, 0.3 * h, 0.7 * h, WATER),
    ]


def _fridge(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    return [
        box(-hx, hx, -hy, hy - 0.01, 0.0, h, c),
        box(-hx, hx, hy - 0.01, hy, 0.68 * h - 0.01, 0.68 * h + 0.01, shade(c, 0.4)),  # freezer
        vcyl(hx - 0.08, hy - 0.015, 0.35 * h, 0.6 * h, 0.012, STEEL),
        vcyl(hx - 0.08, hy - 0.015, 0.75 * h, 0.9 * h, 0.012, STEEL),
    ]


def _stove(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    r = 0.22 * min(hx, hy)
    burners = [
        vcyl(bx * hx / 2, by * hy / 2, h - 0.01, h, r, shade(STEEL, 0.5))
        for bx in (-1, 1)
        for by in (-1, 1)
    ]
    return [
        box(-hx, hx, -hy, hy - 0.01, 0.0, h - 0.03, c),
        box(-hx, hx, -hy, hy, h - 0.03, h - 0.01, BLACK),  # hob
        box(-0.7 * hx, 0.7 * hx, hy - 0.01, hy, 0.2 * h, 0.65 * h, SCREEN),  # oven window
        *burners,
    ]


def _counter(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    n = max(1, round(hx / 0.3))
    return [
        box(-hx, hx, -hy, hy - 0.03, 0.0, 0.94 * h, c),
        box(-hx, hx, -hy, hy, 0.94 * h, h, shade(WHITE, 0.8)),  # worktop
        *[
            box(
                -hx + (2 * i + 1) * hx / n - 0.005,
                -hx + (2 * i + 1) * hx / n + 0.005,
                hy - 0.03,
                hy - 0.02,
                0.05,
                0.9 * h,
                shade(c, 0.5),
            )
            for i in range(n - 1)
        ],
        box(-hx, hx, hy - 0.03, hy - 0.02, 0.75 * h, 0.76 * h, shade(c, 0.5)),  # drawer line
    ]


def _upholstered(hx: float, hy: float, h: float, c: RGB, n_cushions: int) -> list[Part]:
    """Sofa / armchair: base, back, two arms and seat cushions."""
    arm = min(0.15, 0.18 * hx)
    back = min(0.22, 0.3 * hy)
    seat = 0.42 * h
    w = (2 * hx - 2 * arm) / n_cushions
    cushions = [
        box(
            -hx + arm + i * w + 0.01,
            -hx + arm + (i + 1) * w - 0.01,
            -hy + back,
            hy - 0.02,
            seat,
            seat + 0.08,
            shade(c, 1.2),
        )
        for i in range(n_cushions)
    ]
    return [
        box(-hx, hx, -hy, hy, 0.05, seat, c),
        box(-hx, hx, -hy, -hy + back, 0.05, h, shade(c, 0.9)),
        box(-hx, -hx + arm, -hy, hy, 0.05, 0.65 * h, shade(c, 0.85)),
        box(hx - arm, hx, -hy, hy, 0.05, 0.65 * h, shade(c, 0.85)),
        *_legs(hx, hy, 0.05, 0.04, BLACK),
        *cushions,
    ]


def _tv(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    d = min(0.03, hy / 3)
    return [
        box(-0.3 * hx, 0.3 * hx, -hy, hy, 0.0, 0.03, c),  # foot
        vcyl(0.0, -d, 0.03, 0.45 * h, 0.025, c),  # neck
        box(-hx, hx, -2 * d, 0.0, 0.4 * h, h, c),  # bezel
        box(-hx + 0.02, hx - 0.02, 0.0, d / 2, 0.4 * h + 0.02, h - 0.02, SCREEN),
    ]


def _pool_table(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    rim = 0.08
    ball_r = 0.03
    felt = h - 2 * ball_r - 0.005  # balls rest on the felt, just below the rails
    z0 = felt - 0.12
    balls = [
        sphere(bx * hx / 2, by * hy / 3, felt + ball_r, ball_r, col)
        for bx, by, col in ((-1, 0, WHITE), (1, 0, (0.8, 0.1, 0.1)), (1, 1, (0.9, 0.8, 0.1)))
    ]
    return [
        box(-hx + rim, hx - rim, -hy + rim, hy - rim, z0, felt, c),  # cloth
        box(-hx, hx, -hy, -hy + rim, z0, h, WOOD),
        box(-hx, hx, hy - rim, hy, z0, h, WOOD),
        box(-hx, -hx + rim, -hy, hy, z0, h, WOOD),
        box(hx - rim, hx, -hy, hy, z0, h, WOOD),
        *_legs(hx, hy, z0, 0.12, shade(WOOD, 0.8)),
        *balls,
    ]


def _chair(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    seat = 0.45 * h
    return [
        box(-hx, hx, -hy, hy, seat - 0.04, seat, c),
        box(-hx, hx, -hy, -hy + 0.04, seat, h, shade(c, 0.85)),
        *_legs(hx, hy, seat - 0.04, 0.035, shade(c, 0.7)),
    ]


def _desk(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    return [
        box(-hx, hx, -hy, hy, h - 0.03, h, c),
        box(-hx, -hx + 0.03, -hy, hy, 0.0, h - 0.03, shade(c, 0.8)),  # side panel
        box(hx - 0.4 * hx, hx, -hy, hy, 0.0, h - 0.03, shade(c, 0.9)),  # drawer unit
        *[
            box(hx - 0.4 * hx + 0.02, hx - 0.02, hy - 0.005, hy, z, z + 0.01, shade(c, 0.5))
            for z in (0.33 * h, 0.66 * h)
        ],
        box(-hx, hx - 0.4 * hx, -hy, -hy + 0.02, 0.35 * h, h - 0.03, shade(c, 0.8)),  # modesty
    ]


def _bookshelf(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    t = 0.025
    n_shelves = max(2, round(h / 0.4))
    gap = (h - t) / n_shelves
    parts = [
        box(-hx, -hx + t, -hy, hy, 0.0, h, c),
        box(hx - t, hx, -hy, hy, 0.0, h, c),
        box(-hx, hx, -hy, -hy + t, 0.0, h, shade(c, 0.8)),  # back
    ]
    for i in range(n_shelves + 1):
        parts.append(box(-hx + t, hx - t, -hy + t, hy, i * gap, i * gap + t, c))
    # A row of books on every shelf; colours follow a fixed cycle so the piece is deterministic.
    book_w = 0.08
    n_books = max(1, int((2 * hx - 2 * t) / book_w * 0.8))
    for i in range(n_shelves):
        z0 = i * gap + t
        for j in range(n_books):
            x0 = -hx + t + 0.01 + j * book_w
            rgb = BOOK_COLOURS[(i * 3 + j) % len(BOOK_COLOURS)]
            tall = (0.6 + 0.25 * ((i + j * 7) % 3) / 2) * (gap - t)
            parts.append(box(x0, x0 + book_w - 0.008, -hy + t, hy - 0.03, z0, z0 + tall, rgb))
    return parts


def _plant(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    r = min(hx, hy)
    pot_h = 0.3 * h
    return [
        vcyl(0.0, 0.0, 0.0, pot_h, 0.55 * r, TERRACOTTA),
        vcyl(0.0, 0.0, pot_h, pot_h + 0.15 * h, 0.05 * r + 0.01, shade(c, 0.6)),  # stem
        sphere(0.0, 0.0, h - 0.6 * min(r, 0.35 * h), 0.6 * min(r, 0.35 * h), c),
        sphere(0.35 * r, 0.2 * r, pot_h + 0.35 * h, 0.4 * min(r, 0.3 * h), shade(c, 1.2)),
        sphere(-0.3 * r, -0.25 * r, pot_h + 0.3 * h, 0.4 * min(r, 0.3 * h), shade(c, 0.85)),
    ]


def _laundry(hx: float, hy: float, h: float, c: RGB, round_door: bool) -> list[Part]:
    """Washing machine (round glass door) or dryer (square door, dark control strip)."""
    r = 0.32 * min(2 * hx, h)
    door_z = 0.45 * h
    door = (
        ycyl(0.0, hy - 0.01, hy, door_z, r, SCREEN)
        if round_door
        else box(
            -0.7 * r, 0.7 * r, hy - 0.01, hy, door_z - 0.7 * r, door_z + 0.7 * r, shade(c, 0.6)
        )
    )
    return [
        box(-hx, hx, -hy, hy - 0.01, 0.0, 0.88 * h, c),
        box(-hx, hx, -hy, hy, 0.88 * h, h, BLACK if not round_door else shade(c, 0.85)),
        door,
        ycyl(0.6 * hx, hy - 0.01, hy, 0.94 * h, 0.025, STEEL),  # dial
    ]


def _dresser(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    parts = [box(-hx, hx, -hy, hy - 0.01, 0.0, h, c)]
    for i in range(3):
        z0, z1 = 0.05 * h + i * 0.3 * h, 0.05 * h + (i + 1) * 0.3 * h - 0.02
        for sx in (-1, 1):
            x0, x1 = sorted((sx * 0.02, sx * (hx - 0.03)))
            parts.append(box(x0, x1, hy - 0.01, hy, z0, z1, shade(c, 1.15)))
            parts.append(ycyl(sx * hx / 2, hy - 0.01, hy, (z0 + z1) / 2, 0.015, STEEL))
    return parts


def _shower(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    post = 0.02
    return [
        box(-hx, hx, -hy, hy, 0.0, 0.06, PORCELAIN),  # tray
        box(-hx, hx, -hy, -hy + 0.02, 0.06, h, c),  # tiled back panel
        *[vcyl(sx * (hx - post), hy - post, 0.06, h, post, STEEL) for sx in (-1, 1)],
        box(-hx, hx, hy - 2 * post, hy, h - 0.04, h, STEEL),  # rail
        vcyl(0.0, -hy + 0.04, 0.06, 0.85 * h, 0.012, STEEL),  # pipe
        vcyl(0.0, -hy + 0.1, 0.85 * h - 0.02, 0.85 * h, min(0.08, hx, hy - 0.1), STEEL),  # head
    ]


def _cabinet(hx: float, hy: float, h: float, c: RGB) -> list[Part]:
    return [
        box(-hx, hx, -hy, hy - 0.02, 0.0, h - 0.03, c),
        box(-hx, hx, -hy, hy, h - 0.03, h, shade(c, 1.3)),  # top
        box(-hx + 0.03, -0.01, hy - 0.02, hy - 0.01, 0.05, h - 0.08, shade(c, 0.85)),
        box(0.01, hx - 0.03, hy - 0.02, hy - 0.01, 0.05, h - 0.08, shade(c, 0.85)),
        sphere(-0.05, hy - 0.03, 0.6 * h, 0.02, STEEL),
        sphere(0.05, hy - 0.03, 0.6 * h, 0.02, STEEL),
    ]


_Layout = Callable[[float, float, float, RGB], list[Part]]
_LAYOUTS: dict[str, _Layout] = {
    "bed": _bed,
    "nightstand": _nightstand,
    "wardrobe": _wardrobe,
    "toilet": _toilet,
    "sink": _sink,
    "bathtub": _bathtub,
    "fridge": _fridge,
    "stove": _stove,
    "counter": _counter,
    "sofa": lambda hx, hy, h, c: _upholstered(hx, hy, h, c, n_cushions=max(2, round(hx / 0.35))),
    "tv": _tv,
    "coffee table": lambda hx, hy, h, c: _table(hx, hy, h, c, top_t=0.05),
    "pool table": _pool_table,
    "dining table": _table,
    "chair": _chair,
    "desk": _desk,
    "bookshelf": _bookshelf,
    "plant": _plant,
    "washing machine": lambda hx, hy, h, c: _laundry(hx, hy, h, c, round_door=True),
    "dryer": lambda hx, hy, h, c: _laundry(hx, hy, h, c, round_door=False),
    "armchair": lambda hx, hy, h, c: _upholstered(hx, hy, h, c, n_cushions=1),
    "dresser": _dresser,
    "shower": _shower,
    "cabinet": _cabinet,
}
assert set(_LAYOUTS) == set(FURNITURE_CATEGORIES), "every furniture category needs a layout"


def furniture_parts(category: str, sx: float, sy: float, height: float, rgb: RGB) -> list[Part]:
    """The primitives of one piece of ``category`` with footprint ``sx`` x ``sy`` (local x, y,
    before the piece's yaw), ``height`` metres tall and main colour ``rgb``."""
    layout = _LAYOUTS.get(category)
    if layout is None:
        raise ValueError(f"furniture category {category!r} is not one of {FURNITURE_CATEGORIES}")
    if not (sx > 0 and sy > 0 and height > 0):
        raise ValueError(
            f"furniture {category!r} needs a positive size and height, got ({sx}, {sy}), {height}"
        )
    return layout(sx / 2, sy / 2, height, tuple(rgb))
