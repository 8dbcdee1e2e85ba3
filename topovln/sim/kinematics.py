"""Discrete agent motion (VLN-CE action space) with collision checks against a navigation grid.

The agent is a point (its centre) moving on the navigable cells of a grid that already accounts
for the agent's radius. Headings are whole multiples of 15 degrees, stored exactly as an integer
number of steps so that turning never accumulates floating point error.

Example:
    >>> grid = NavGrid.from_house(generate_house(seed=0))
    >>> state = AgentState(*grid.sample_navigable(np.random.default_rng(0), 1)[0], heading=0.0)
    >>> state, collided = step_agent(state, Action.TURN_LEFT, grid)
    >>> state.steps, round(math.degrees(state.heading))
    (1, 15)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Protocol

import numpy as np

from topovln.world.geometry import FORWARD_M, N_SECTORS, TURN_RAD

_STEP_DEG = 15.0
# A heading must be within this of a multiple of 15 degrees (radians); larger offsets are errors.
_HEADING_TOL = 1e-6


class Action(IntEnum):
    """VLN-CE discrete actions."""

    STOP = 0
    FORWARD = 1
    TURN_LEFT = 2  # counter-clockwise
    TURN_RIGHT = 3


class SegmentChecker(Protocol):
    """What motion needs from a navigation grid (``topovln.world.navgrid.NavGrid`` is one)."""

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        """True when the agent's centre can move along the straight segment from a to b."""
        ...


@dataclass(frozen=True)
class AgentState:
    """Agent position (world metres) and heading (radians, ccw from +x).

    ``heading`` must be a multiple of 15 degrees (any winding); it is stored canonically as
    ``steps * 15 deg`` with ``steps`` in 0..23, so equal headings compare equal exactly.
    """

    x: float
    y: float
    heading: float = 0.0
    steps: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        k = self.heading / TURN_RAD
        if not math.isfinite(k) or abs(k - round(k)) * TURN_RAD > _HEADING_TOL:
            raise ValueError(
                f"AgentState.heading={self.heading!r} rad is not a multiple of 15 degrees"
            )
        steps = int(round(k)) % N_SECTORS
        object.__setattr__(self, "steps", steps)
        object.__setattr__(self, "heading", steps * TURN_RAD)
        object.__setattr__(self, "x", float(self.x))
        object.__setattr__(self, "y", float(self.y))

    @classmethod
    def from_steps(cls, x: float, y: float, steps: int) -> AgentState:
        """State facing ``steps * 15`` degrees."""
        return cls(x, y, (int(steps) % N_SECTORS) * TURN_RAD)

    @property
    def position(self) -> np.ndarray:
        """World (x, y) as a float64 array of shape (2,)."""
        return np.array([self.x, self.y])


def turn_steps(turn_deg: float) -> int:
    """Number of 15 degree steps in one turn of ``turn_deg`` degrees (must be a positive
    multiple of 15)."""
    k = turn_deg / _STEP_DEG
    if turn_deg <= 0 or abs(k - round(k)) > 1e-9:
        raise ValueError(f"turn_deg={turn_deg!r} must be a positive multiple of 15 degrees")
    return int(round(k))


def step_agent(
    state: AgentState,
    action: int,
    navgrid: SegmentChecker,
    forward: float = FORWARD_M,
    turn_deg: float = _STEP_DEG,
    sliding: bool = False,
) -> tuple[AgentState, bool]:
    """Apply one action; returns the new state and whether a forward move hit an obstacle.

    A blocked forward move leaves the agent in place; with ``sliding=True`` the agent instead
    moves along the obstacle (the motion projected on the world x or y axis, whichever is free;
    the longer projection first) and the move still counts as a collision. STOP changes nothing.
    """
    try:
        action = Action(int(action))
    except ValueError:
        raise ValueError(
            f"action={action!r} is not one of {[f'{a.name}={a.value}' for a in Action]}"
        ) from None
    if action == Action.STOP:
        return state, False
    if action in (Action.TURN_LEFT, Action.TURN_RIGHT):
        k = turn_steps(turn_deg)
        return AgentState.from_steps(
            state.x, state.y, state.steps + (k if action == Action.TURN_LEFT else -k)
        ), False
    a = state.position
    delta = forward * np.array([math.cos(state.heading), math.sin(state.heading)])
    if navgrid.segment_free(a, a + delta):
        b = a + delta
        return AgentState.from_steps(b[0], b[1], state.steps), False
    if sliding:
        # Try the axis with the larger motion first, so sliding follows the intended direction.
        for axis in np.argsort(-np.abs(delta), kind="stable"):
            if abs(delta[axis]) < 1e-9:
                continue
            b = a.copy()
            b[axis] += delta[axis]
            if navgrid.segment_free(a, b):
                return AgentState.from_steps(b[0], b[1], state.steps), True
    return state, True
