import math
from dataclasses import replace

import numpy as np
import pytest

from topovln.world import HouseConfig, NavGrid, generate_house


def corridor_grid():
    """A 2 m x 2 m free square at 0.05 m with a wall from the left edge to x = 1.5 m at y = 1 m."""
    free = np.ones((40, 40), dtype=bool)
    free[19:21, :30] = False
    return NavGrid(free, origin=(0.025, 0.025), cell=0.05)


def test_coordinates_round_trip():
    g = corridor_grid()
    ij = np.array([[0, 0], [5, 7], [39, 39]])
    assert (g.to_cell(g.to_world(ij)) == ij).all()
    assert tuple(g.to_cell(np.array([0.0, 0.0]))) == (0, 0)
    assert tuple(g.to_cell(np.array([0.049, 0.051]))) == (1, 0)
    assert not g.is_navigable(np.array([-1.0, 0.5]))  # off the grid
    assert g.is_navigable(np.array([[0.5, 0.5], [0.5, 0.98]])).tolist() == [True, False]


def test_geodesic_goes_around_the_wall():
    g = corridor_grid()
    a, b = np.array([0.5, 0.5]), np.array([0.5, 1.5])
    d = g.geodesic_distance(a, b)
    around = 2 * math.hypot(1.0, 0.45) + 0.1  # round the wall's end, (1.5, 0.95)-(1.5, 1.05)
    assert around <= d <= around + 2 * g.cell
    i, j = g.to_cell(a)
    assert around <= g.distance_field(b)[i, j] <= 1.083 * around + 2 * g.cell
    assert not g.segment_free(a, b)
    assert g.segment_free(a, np.array([1.9, 0.5]))
    path = g.shortest_path(a, b)
    assert np.allclose(path[0], a) and np.allclose(path[-1], b)
    assert all(g.segment_free(p, q) for p, q in zip(path[:-1], path[1:], strict=True))
    assert len(path) <= 6  # line-of-sight shortcuts leave the corners round the wall end
    assert g.geodesic_distance(a, a) == 0.0


def test_distance_field_is_cached_and_read_only():
    g = corridor_grid()
    goal = np.array([1.0, 1.5])
    f = g.distance_field(goal)
    assert f is g.distance_field(goal)
    i, j = g.to_cell(goal)
    assert f[i, j] == 0.0
    assert np.isinf(f[~g.free]).all()
    with pytest.raises(ValueError):
        f[0, 0] = 1.0


def test_near_distances_are_the_distance_field_below_the_radius():
    g = corridor_grid()
    goal = np.array([0.5, 1.5])  # above the wall: the points below it are far round its end
    ij = np.stack(np.nonzero(g.free), 1)[::7]
    points = g.to_world(ij)
    field = g.distance_field(goal)[ij[:, 0], ij[:, 1]]
    near = g.near_distances(goal, points, 0.8)
    inside = field < 0.8
    assert inside.sum() > 10 and (~inside).sum() > 10
    np.testing.assert_allclose(near[inside], field[inside])
    assert np.isinf(near[~inside]).all()
    assert np.isinf(g.near_distances(goal, np.array([[9.0, 9.0]]), 0.8)).all()  # off the grid


def test_sampling_and_components():
    free = np.zeros((30, 30), dtype=bool)
    free[2:20, 2:20] = True  # big
    free[25:28, 25:28] = True  # small, separate
    g = NavGrid(free, origin=(0.0, 0.0), cell=0.1)
    assert g.component_labels.max() == 2
    assert (g.component_labels[free] > 0).all()
    pts = g.sample_navigable(np.random.default_rng(3), 500)
    assert g.is_navigable(pts).all()
    assert (g.component_labels[tuple(g.to_cell(pts).T)] == 1).all()
    again = g.sample_navigable(np.random.default_rng(3), 500)
    assert np.array_equal(pts, again)
    assert math.isclose(g.navigable_area, (18 * 18 + 9) * 0.01)
    far = np.array([2.7, 2.7 - 0.5])  # below the small component
    assert g.is_navigable(g.snap(far))
    inside = np.array([1.0, 1.0])
    assert np.array_equal(g.snap(inside), inside)
    assert math.isinf(g.geodesic_distance(inside, np.array([2.6, 2.6])))
    with pytest.raises(ValueError, match="no navigable path"):
        g.shortest_path(inside, np.array([2.6, 2.6]))


def test_bad_arguments():
    with pytest.raises(ValueError, match="bool"):
        NavGrid(np.ones((3, 3)), (0, 0), 0.1)
    with pytest.raises(ValueError, match="cell"):
        NavGrid(np.ones((3, 3), bool), (0, 0), 0.0)
    with pytest.raises(ValueError, match="agent_radius"):
        NavGrid.from_house(generate_house(0), agent_radius=-0.1)


def test_empty_room_free_area_matches_the_inflated_interior():
    cfg = HouseConfig(min_area=12, max_area=12, min_room_side=3.0, room_area=12.0)
    house = generate_house(0, cfg)
    assert len(house.rooms) == 1
    house = replace(house, furniture=())
    g = NavGrid.from_house(house, cell=0.05, agent_radius=0.18)
    r = house.rooms[0]
    inner = 0.05 + 0.18  # half wall plus radius
    expect = (r.x1 - r.x0 - 2 * inner) * (r.y1 - r.y0 - 2 * inner)
    assert abs(g.navigable_area - expect) < 0.05 * 2 * (r.x1 - r.x0 + r.y1 - r.y0)
    assert not g.is_navigable(np.array([r.x0 + 0.1, r.center[1]]))
    assert g.is_navigable(np.array(r.center))


def test_house_geodesics_paths_and_room_lookup(houses, grids):
    rng = np.random.default_rng(0)
    for h, g in list(zip(houses, grids, strict=True))[:10]:
        a, b = g.sample_navigable(rng, 2)
        d = g.geodesic_distance(a, b)
        assert d >= math.hypot(*(a - b)) - 1e-9
        path = g.shortest_path(a, b)
        assert np.allclose(path[0], a) and np.allclose(path[-1], b)
        assert g.is_navigable(path).all()
        length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
        assert math.hypot(*(a - b)) - 1e-9 <= length == pytest.approx(d)
        i, j = g.to_cell(a)
        assert d <= g.distance_field(b)[i, j] + 2 * g.cell
        # room_at agrees with the rectangles: interior points belong to exactly their room.
        for r in h.rooms:
            xy = rng.uniform([r.x0 + 0.06, r.y0 + 0.06], [r.x1 - 0.06, r.y1 - 0.06], (20, 2))
            assert all(h.room_at(x, y) is r for x, y in xy)
        x0, y0, x1, y1 = h.bounds
        assert h.room_at(x0 - 1.0, y0) is None and h.room_at(x1 + 1.0, y1 + 1.0) is None
