import numpy as np
import pytest

from topovln.expert import ExpertConfig, ExpertFollower, ExpertPlanner, path_length, point_along
from topovln.sim.kinematics import Action, AgentState, step_agent
from topovln.world import NavGrid, generate_house


@pytest.fixture(scope="module")
def grid():
    return NavGrid.from_house(generate_house(7))


@pytest.fixture(scope="module")
def planner(grid):
    return ExpertPlanner(grid)


def _pairs(grid, n, min_dist, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        a, b = grid.sample_navigable(rng, 2)
        if grid.geodesic_distance(a, b) >= min_dist:
            out.append((a, b))
    return out


def test_shortest_path_is_navigable_and_ends_right(grid, planner):
    for a, b in _pairs(grid, 5, 3.0):
        path = planner.shortest_path(a, b)
        np.testing.assert_allclose(path[0], a)
        np.testing.assert_allclose(path[-1], b)
        dense = np.concatenate(
            [np.linspace(p, q, 20) for p, q in zip(path[:-1], path[1:], strict=True)]
        )
        assert all(grid.is_navigable(p) for p in dense[1:-1])
        length = path_length(path)
        assert length >= np.linalg.norm(b - a) - 1e-6
        # The wall penalty bends paths away from walls, but not absurdly.
        assert length <= 1.5 * grid.geodesic_distance(a, b) + 0.5


def test_wall_penalty_keeps_distance_from_walls(grid):
    plain = ExpertPlanner(grid, ExpertConfig(wall_penalty=0.0))
    careful = ExpertPlanner(grid, ExpertConfig(wall_penalty=8.0))
    from scipy import ndimage

    clearance = ndimage.distance_transform_edt(grid.free) * grid.cell

    def mean_clearance(path):
        dense = np.concatenate(
            [np.linspace(p, q, 20) for p, q in zip(path[:-1], path[1:], strict=True)]
        )
        ij = grid.to_cell(dense)
        return clearance[ij[:, 0], ij[:, 1]].mean()

    pairs = _pairs(grid, 6, 4.0, seed=1)
    plain_c = np.mean([mean_clearance(plain.shortest_path(a, b)) for a, b in pairs])
    careful_c = np.mean([mean_clearance(careful.shortest_path(a, b)) for a, b in pairs])
    assert careful_c > plain_c


def test_waypoint_lookahead(planner, grid):
    ((a, b),) = _pairs(grid, 1, 4.0, seed=2)
    wp, dist = planner.waypoint(a, b, lookahead=1.0)
    assert dist == pytest.approx(1.0)
    assert np.linalg.norm(wp - a) <= 1.0 + 1e-6
    # Close to the subgoal the waypoint is the subgoal itself, at its path distance.
    path = planner.shortest_path(a, b)
    near, _ = point_along(path, path_length(path) - 0.5)
    wp, dist = planner.waypoint(near, b, lookahead=1.0)
    np.testing.assert_allclose(wp, b)
    assert dist < 1.0


def _drive(grid, follower, a, b, heading_steps, max_steps=400):
    state = AgentState.from_steps(a[0], a[1], heading_steps)
    for _ in range(max_steps):
        action = follower.act(state.position, state.heading, b)
        if action == Action.STOP:
            break
        state, _ = step_agent(state, action, grid)
    return np.linalg.norm(state.position - b)


def test_follower_reaches_far_goals(grid, planner):
    follower = ExpertFollower(planner)
    errors = [_drive(grid, follower, a, b, k) for k, (a, b) in enumerate(_pairs(grid, 20, 5.0))]
    assert np.mean(np.array(errors) <= 0.5) >= 0.95


@pytest.mark.slow
def test_follower_reaches_far_goals_200_trials():
    hits = []
    for seed in range(10):
        grid = NavGrid.from_house(generate_house(100 + seed))
        follower = ExpertFollower(ExpertPlanner(grid))
        pairs = _pairs(grid, 20, 5.0, seed=seed)
        hits += [_drive(grid, follower, a, b, k) <= 0.5 for k, (a, b) in enumerate(pairs)]
    assert np.mean(hits) >= 0.99


def test_unreachable_goal_is_an_error(grid, planner):
    a = grid.sample_navigable(np.random.default_rng(0), 1)[0]
    with pytest.raises(ValueError, match="not navigable|no path"):
        planner.shortest_path(a, np.array([-50.0, -50.0]))
