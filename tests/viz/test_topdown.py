import numpy as np
import pytest
from scipy import ndimage

from topovln.viz import TopDownCanvas, draw_house
from topovln.viz.topdown import DOOR, MARGIN, ROOM_COLOURS, TITLE_H, WALL
from topovln.world import NavGrid, generate_house


@pytest.fixture(scope="module")
def house():
    return generate_house(0)


def px(img, canvas, xy):
    c, r = canvas.world_to_px(np.asarray(xy, dtype=float))
    return tuple(int(v) for v in img[r, c])


def test_plan_shape_and_transform(house):
    canvas = TopDownCanvas.for_house(house, px_per_m=40)
    img = draw_house(house, px_per_m=40)
    assert img.dtype == np.uint8 and img.shape == (canvas.height, canvas.width, 3)
    assert tuple(canvas.world_to_px(np.array([canvas.x0, canvas.y1]))) == (MARGIN, TITLE_H + MARGIN)
    # x to the right, world y upwards.
    c0, r0 = canvas.world_to_px(np.array([1.0, 1.0]))
    c1, r1 = canvas.world_to_px(np.array([2.0, 2.0]))
    assert c1 - c0 == 40 and r0 - r1 == 40
    wider = draw_house(house, px_per_m=80)
    assert wider.shape[1] > img.shape[1] and wider.shape[0] > img.shape[0]


def test_walls_doors_and_rooms_are_drawn(house):
    canvas = TopDownCanvas.for_house(house)
    img = draw_house(house, canvas=canvas)
    for d in house.doors:
        assert px(img, canvas, (d.x, d.y)) == DOOR
    long_walls = [w for w in house.walls if max(w.sx, w.sy) > 2.0]
    for w in long_walls[:10]:
        assert px(img, canvas, (w.x, w.y)) == WALL
    # Every room type present gets its colour somewhere in the plan.
    for t in {r.type for r in house.rooms}:
        assert (img == np.array(ROOM_COLOURS[t], np.uint8)).all(axis=-1).sum() > 100, t


def test_navgrid_overlay_shades_only_blocked_cells_inside_rooms(house):
    grid = NavGrid.from_house(house)
    canvas = TopDownCanvas.for_house(house)
    plain = draw_house(house, canvas=canvas)
    shaded = draw_house(house, canvas=canvas, navgrid=grid)
    changed = (plain != shaded).any(axis=-1)
    assert changed.sum() > 1000

    # 0.1 m from a wall's centre line the agent (radius 0.18) cannot be: that pixel is shaded,
    # unless a door or a piece of furniture is there.
    def clear(x, y):
        return not any(np.hypot(x - d.x, y - d.y) < 0.7 for d in house.doors) and not any(
            f.footprint[0] - 0.05 <= x <= f.footprint[2] + 0.05
            and f.footprint[1] - 0.05 <= y <= f.footprint[3] + 0.05
            for f in house.furniture
        )

    near_walls = [
        xy
        for r in house.rooms
        # Off the centre lines, where room labels are drawn.
        for xy in (
            (r.x0 + 0.1, r.y0 + 0.3 * (r.y1 - r.y0)),
            (r.x0 + 0.3 * (r.x1 - r.x0), r.y1 - 0.1),
        )
        if clear(*xy)
    ]
    assert near_walls
    for xy in near_walls:
        assert px(shaded, canvas, xy) != px(plain, canvas, xy), xy
    # Well inside the free space nothing changes.
    inner = ndimage.binary_erosion(grid.free, np.ones((5, 5), bool))
    cells = np.argwhere(inner)[::97]
    c, r = canvas.world_to_px(grid.to_world(cells)).T
    assert not changed[r, c].any()
    outside = canvas.world_to_px(np.array([canvas.x0, canvas.y0]))  # plan corner, off the house
    assert not changed[outside[1] + 2, outside[0] - 2]


def test_drawing_on_top_of_the_plan(house):
    canvas = TopDownCanvas.for_house(house)
    img = draw_house(house, canvas=canvas)
    before = img.copy()
    canvas.polyline(img, [house.rooms[0].center, house.rooms[-1].center], (0, 0, 255), 3)
    canvas.point(img, house.rooms[0].center, (255, 0, 0), 5)
    assert px(img, canvas, house.rooms[0].center) == (255, 0, 0)
    assert (img != before).any(axis=-1).sum() > 50


def test_bad_scale_is_rejected(house):
    with pytest.raises(ValueError, match="px_per_m"):
        draw_house(house, px_per_m=0)
