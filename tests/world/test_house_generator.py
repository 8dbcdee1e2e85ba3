import math

import networkx as nx
import numpy as np
import pytest

from topovln.world import (
    FURNITURE_CATEGORIES,
    ROOM_TYPES,
    HouseConfig,
    generate_house,
)
from topovln.world.furnish import door_zone, essentials

TOL = 1e-6


def overlap(a, b):
    return a[0] < b[2] - TOL and b[0] < a[2] - TOL and a[1] < b[3] - TOL and b[1] < a[3] - TOL


def test_same_seed_gives_identical_bytes():
    assert generate_house(11).to_json() == generate_house(11).to_json()
    cfg = HouseConfig(min_area=80, max_area=90, furniture_density=0.5)
    assert generate_house(11, cfg).to_json() == generate_house(11, cfg).to_json()


def test_different_seeds_give_different_houses(houses):
    assert len({h.to_json() for h in houses}) == len(houses)


def test_area_within_configured_range(houses):
    cfg = HouseConfig()
    assert all(cfg.min_area <= h.area <= cfg.max_area for h in houses)
    small = HouseConfig(min_area=40, max_area=45)
    assert all(40 <= generate_house(s, small).area <= 45 for s in range(5))


def test_rooms_tile_the_outline_without_overlap(houses):
    for h in houses:
        x0, y0, x1, y1 = h.bounds
        assert math.isclose(h.area, (x1 - x0) * (y1 - y0), abs_tol=1e-6)
        rects = [(r.x0, r.y0, r.x1, r.y1) for r in h.rooms]
        assert not any(overlap(a, b) for i, a in enumerate(rects) for b in rects[:i])
        sides = [min(r.x1 - r.x0, r.y1 - r.y0) for r in h.rooms if r.type != "hallway"]
        assert min(sides) >= 2.4 - TOL


def test_room_types_cover_the_essentials_and_vary(houses):
    seen = set()
    for h in houses:
        types = [r.type for r in h.rooms]
        assert set(types) <= set(ROOM_TYPES)
        assert {"bedroom", "bathroom", "kitchen", "living room"} <= set(types), h.seed
        seen |= set(types)
    assert len(seen) >= 8, seen


def test_furniture_categories_vary(houses):
    seen = {f.category for h in houses for f in h.furniture}
    assert seen <= set(FURNITURE_CATEGORIES)
    assert len(seen) >= 20, seen


def test_every_room_has_its_essential_furniture(houses):
    for h in houses:
        for r in h.rooms:
            present = {f.category for f in h.furniture if f.room == r.id}
            for options in essentials(r.type):
                assert set(options) & present, (h.seed, r.id, r.type, options)


def test_doors_sit_in_shared_walls_away_from_corners_and_connect_all_rooms(houses):
    for h in houses:
        g = nx.Graph()
        g.add_nodes_from(r.id for r in h.rooms)
        for d in h.doors:
            a, b = (h.rooms[k] for k in d.rooms)
            assert math.isclose(d.width, 0.9)
            if d.axis == "y":  # wall on a line x = const
                assert (
                    math.isclose(d.x, a.x1)
                    and math.isclose(d.x, b.x0)
                    or math.isclose(d.x, a.x0)
                    and math.isclose(d.x, b.x1)
                )
                lo, hi, c = max(a.y0, b.y0), min(a.y1, b.y1), d.y
            else:
                assert (
                    math.isclose(d.y, a.y1)
                    and math.isclose(d.y, b.y0)
                    or math.isclose(d.y, a.y0)
                    and math.isclose(d.y, b.y1)
                )
                lo, hi, c = max(a.x0, b.x0), min(a.x1, b.x1), d.x
            assert lo + 0.3 + d.width / 2 - TOL <= c <= hi - 0.3 - d.width / 2 + TOL
            g.add_edge(*d.rooms)
        assert nx.is_connected(g), h.seed
        for r in h.rooms:  # bathrooms and laundry rooms have one door
            if r.type in ("bathroom", "laundry room"):
                assert sum(r.id in d.rooms for d in h.doors) == 1


def test_walls_close_every_room_except_at_doors(houses):
    for h in houses:
        boxes = [(w.x - w.sx / 2, w.y - w.sy / 2, w.x + w.sx / 2, w.y + w.sy / 2) for w in h.walls]
        for d in h.doors:
            gx, gy = (d.width / 2, 0.05) if d.axis == "x" else (0.05, d.width / 2)
            gap = (d.x - gx, d.y - gy, d.x + gx, d.y + gy)
            assert not any(overlap(gap, b) for b in boxes), (h.seed, d)
        # The middle of every room edge away from doors is covered by a wall box.
        for r in h.rooms:
            for x, y in (
                (r.center[0], r.y0),
                (r.center[0], r.y1),
                (r.x0, r.center[1]),
                (r.x1, r.center[1]),
            ):
                if any(math.hypot(x - d.x, y - d.y) < 0.6 for d in h.doors):
                    continue
                assert any(b[0] <= x <= b[2] and b[1] <= y <= b[3] for b in boxes), (h.seed, r.id)
        assert all(w.height == h.ceiling_height for w in h.walls)
        assert any(w.room == -1 for w in h.walls)


def test_furniture_inside_rooms_without_overlap_and_clear_of_doors(houses):
    for h in houses:
        half = h.wall_thickness / 2
        fps = [f.footprint for f in h.furniture]
        for f, fp in zip(h.furniture, fps, strict=True):
            r = h.rooms[f.room]
            assert r.x0 + half - TOL <= fp[0] and fp[2] <= r.x1 - half + TOL
            assert r.y0 + half - TOL <= fp[1] and fp[3] <= r.y1 - half + TOL
            assert math.isclose(f.yaw / (math.pi / 2), round(f.yaw / (math.pi / 2)), abs_tol=1e-5)
            assert f.height > 0 and min(f.size) > 0
        assert not any(overlap(a, b) for i, a in enumerate(fps) for b in fps[:i]), h.seed
        zones = [door_zone(d, 1.0) for d in h.doors]
        assert not any(overlap(fp, z) for fp in fps for z in zones), h.seed


def test_every_room_reachable_from_every_other(houses, grids):
    for h, g in zip(houses, grids, strict=True):
        assert g.component_labels.max() == 1, h.seed
        points = []
        for r in h.rooms:
            half = h.wall_thickness / 2
            (i0, j0), (i1, j1) = g.to_cell(
                np.array([[r.x0 + half, r.y0 + half], [r.x1 - half, r.y1 - half]])
            )
            cells = np.argwhere(g.free[i0 : i1 + 1, j0 : j1 + 1]) + [i0, j0]
            assert len(cells), (h.seed, r.id)
            points.append(g.to_world(cells[len(cells) // 2]))
        field = g.distance_field(points[0])
        for p in points[1:]:
            i, j = g.to_cell(p)
            assert np.isfinite(field[i, j]), h.seed


def test_materials_depend_on_room_type_with_variation(houses):
    bath_floors = {
        r.floor.name.split()[-1] for h in houses for r in h.rooms if r.type == "bathroom"
    }
    assert bath_floors <= {"tiles", "stone"}
    bedroom_rgb = {r.floor.rgb for h in houses for r in h.rooms if r.type == "bedroom"}
    assert len(bedroom_rgb) > 10
    for h in houses:
        for r in h.rooms:
            assert all(0 <= c <= 1 for c in r.floor.rgb + r.wall.rgb)


def test_density_zero_keeps_only_essentials():
    full = generate_house(4)
    bare = generate_house(4, HouseConfig(furniture_density=0.0))
    assert len(bare.furniture) < len(full.furniture)
    assert "plant" not in {f.category for f in bare.furniture}


@pytest.mark.parametrize("seed", [-1, 2.5, "3", True])
def test_bad_seed_is_rejected_by_name(seed):
    with pytest.raises(ValueError, match="seed"):
        generate_house(seed)
    with pytest.raises(ValueError, match=repr(seed).replace(".", r"\.")):
        generate_house(seed)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"min_area": -5}, "min_area"),
        ({"max_area": 50}, "max_area"),
        ({"door_width": 0.3}, "door_width"),
        ({"min_room_side": 1.2}, "min_room_side"),
        ({"furniture_density": 3.0}, "furniture_density"),
        ({"extra_door_prob": 1.5}, "extra_door_prob"),
        ({"hallway_width_max": 1.0}, "hallway_width_max"),
        ({"nav_cell": 0.0}, "nav_cell"),
        ({"ceiling_height": "tall"}, "ceiling_height"),
        ({"wall_thickness": float("nan")}, "wall_thickness"),
    ],
)
def test_config_validation_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"HouseConfig.{field}"):
        HouseConfig(**kwargs)
