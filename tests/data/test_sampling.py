"""R2R-style path sampling and the expert's ground truth, on a generated house (no rendering)."""

import numpy as np
import pytest

from topovln.data.config import DatasetConfig
from topovln.data.sampling import PathSampler, resample_path
from topovln.expert import ExpertPlanner
from topovln.sim.kinematics import Action, AgentState, step_agent
from topovln.world import NavGrid, generate_house


@pytest.fixture(scope="module")
def sampled():
    house = generate_house(4)
    grid = NavGrid.from_house(house)
    sampler = PathSampler(house, grid, ExpertPlanner(grid), DatasetConfig())
    rng = np.random.default_rng(0)
    return house, grid, [sampler.sample(rng) for _ in range(6)]


def test_resample_path_keeps_ends_and_equal_steps():
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.3]])
    pts = resample_path(path, 0.5)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.array_equal(pts[0], path[0]) and np.array_equal(pts[-1], path[-1])
    assert len(pts) == 10  # 4.3 m in 9 steps of 0.478 m (chords at the corner are shorter)
    assert steps.max() <= 0.5 + 1e-9
    assert np.array_equal(
        resample_path(np.array([[1.0, 1.0], [1.2, 1.0]]), 0.5), [[1.0, 1.0], [1.2, 1.0]]
    )


def test_paths_follow_r2r_rules(sampled):
    house, grid, paths = sampled
    cfg = DatasetConfig()
    for p in paths:
        rooms = house.room_at(*p.start), house.room_at(*p.goal)
        assert None not in rooms and rooms[0].id != rooms[1].id
        assert cfg.min_geodesic <= p.geodesic <= cfg.max_geodesic
        both = grid.geodesic_distance(p.start, p.goal), grid.geodesic_distance(p.goal, p.start)
        assert p.geodesic == round(min(both), 4)
        assert np.array_equal(p.reference[0], p.start) and np.array_equal(p.reference[-1], p.goal)
        steps = np.linalg.norm(np.diff(p.reference, axis=0), axis=1)
        assert steps.max() <= cfg.reference_step + 1e-3 and steps.mean() > 0.35
        assert 0 <= p.heading_steps < 24
    assert len({p.heading_steps for p in paths}) > 1


def test_ground_truth_replays_and_reaches_the_goal(sampled):
    _, grid, paths = sampled
    for p in paths:
        gt = p.ground_truth
        assert gt.actions[-1] == Action.STOP and Action.STOP not in gt.actions[:-1]
        state = AgentState.from_steps(*p.start, p.heading_steps)
        for loc, action in zip(gt.locations, gt.actions, strict=True):
            assert np.allclose(loc, state.position, atol=1e-4)
            state, _ = step_agent(state, action, grid)
        assert np.linalg.norm(state.position - p.goal) <= 0.3 + 1e-6  # the expert's stop radius
        assert gt.forward_steps * 0.25 >= p.geodesic - 0.3


def test_sampling_is_deterministic():
    house = generate_house(4)
    grid = NavGrid.from_house(house)
    sampler = PathSampler(house, grid, ExpertPlanner(grid), DatasetConfig())
    a = sampler.sample(np.random.default_rng(5))
    b = sampler.sample(np.random.default_rng(5))
    assert np.array_equal(a.reference, b.reference) and a.ground_truth == b.ground_truth


def test_impossible_range_names_the_house():
    house = generate_house(4)
    grid = NavGrid.from_house(house)
    cfg = DatasetConfig(min_geodesic=90.0, max_geodesic=99.0, sample_tries=5)
    with pytest.raises(ValueError, match="house seed 4: no episode path after 5 start points"):
        PathSampler(house, grid, ExpertPlanner(grid), cfg).sample(np.random.default_rng(0))
