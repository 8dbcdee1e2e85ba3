"""Discrete motion: forward steps, exact turns, collisions and sliding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from topovln.sim.kinematics import Action, AgentState, step_agent
from topovln.world.geometry import TURN_RAD
from topovln.world.navgrid import NavGrid


class RectGrid:
    """Free space = the rectangle [0, 2] x [0, 1] (a minimal stand-in for a NavGrid)."""

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        t = np.linspace(0.0, 1.0, 50)[:, None]
        p = np.asarray(a) + t * (np.asarray(b) - np.asarray(a))
        return bool(((p >= 0) & (p <= [2.0, 1.0])).all())


GRID = RectGrid()


def test_forward_moves_along_heading():
    s, hit = step_agent(AgentState(0.5, 0.5, 0.0), Action.FORWARD, GRID)
    assert not hit and (s.x, s.y, s.heading) == (0.75, 0.5, 0.0)
    s, hit = step_agent(AgentState(0.5, 0.2, math.pi / 2), Action.FORWARD, GRID, forward=0.5)
    assert not hit and s.x == pytest.approx(0.5) and s.y == pytest.approx(0.7)


def test_turns_are_exact_and_wrap():
    s = AgentState(1.0, 0.5, 0.0)
    s, hit = step_agent(s, Action.TURN_RIGHT, GRID)
    assert not hit and s.steps == 23 and s.heading == 23 * TURN_RAD
    for _ in range(25):
        s, _ = step_agent(s, Action.TURN_LEFT, GRID)
    assert s.steps == 0 and s.heading == 0.0 and s.position.tolist() == [1.0, 0.5]
    s, _ = step_agent(s, Action.TURN_LEFT, GRID, turn_deg=30)
    assert s.steps == 2
    rng = np.random.default_rng(0)
    k = 0
    for a in rng.choice([Action.TURN_LEFT, Action.TURN_RIGHT], size=1000):
        s, _ = step_agent(s, a, GRID)
        k += 1 if a == Action.TURN_LEFT else -1
    assert s.steps == (2 + k) % 24 and s.heading == ((2 + k) % 24) * TURN_RAD


def test_state_validation_and_canonical_heading():
    assert AgentState(0, 0, 2 * math.pi + TURN_RAD) == AgentState(0, 0, TURN_RAD)
    assert AgentState(0, 0, -TURN_RAD).steps == 23
    with pytest.raises(ValueError, match="heading=0.1 rad is not a multiple of 15 degrees"):
        AgentState(0, 0, 0.1)
    with pytest.raises(ValueError, match="action=7"):
        step_agent(AgentState(0, 0), 7, GRID)
    with pytest.raises(ValueError, match="turn_deg=10"):
        step_agent(AgentState(0, 0), Action.TURN_LEFT, GRID, turn_deg=10)


def test_stop_changes_nothing():
    s = AgentState(1.0, 0.5, TURN_RAD)
    assert step_agent(s, Action.STOP, GRID) == (s, False)


def test_collision_leaves_agent_in_place():
    s = AgentState(1.9, 0.5, 0.0)
    assert step_agent(s, Action.FORWARD, GRID) == (s, True)
    assert step_agent(s, Action.FORWARD, GRID, sliding=True) == (s, True)  # no sideways motion


def test_sliding_follows_the_free_axis():
    s = AgentState(1.9, 0.5, math.radians(30))
    assert step_agent(s, Action.FORWARD, GRID) == (s, True)
    slid, hit = step_agent(s, Action.FORWARD, GRID, sliding=True)
    assert (
        hit and slid.x == 1.9 and slid.y == pytest.approx(0.5 + 0.25 * math.sin(math.radians(30)))
    )
    corner = AgentState(1.9, 0.9, math.radians(45))
    assert step_agent(corner, Action.FORWARD, GRID, sliding=True) == (corner, True)


def test_collides_with_a_real_wall(house):
    grid = NavGrid.from_house(house)
    # The wall x = 4 has its face at 3.95; the agent's centre stays 0.18 m from it.
    s = AgentState(3.6, 0.6, 0.0)
    assert step_agent(s, Action.FORWARD, grid) == (s, True)
    moved, hit = step_agent(AgentState(3.3, 0.6, 0.0), Action.FORWARD, grid)
    assert not hit and moved.x == pytest.approx(3.55)
