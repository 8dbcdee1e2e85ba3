"""Exploration trajectories (appendix A.1): the agent drives to sampled waypoints with the expert
follower, and its poses are recorded step by step.

Waypoints are sampled in navigable space, each chosen among a few random candidates as the one
farthest from everywhere the agent has already been (over all trajectories so far), so ten
trajectories cover the house the way deliberate exploration would. Motion goes through the
simulator's kinematics (0.25 m forward, 15 degree turns, collisions), so every recorded pose is
one the agent really reached.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topovln.expert import ExpertFollower
from topovln.sim.kinematics import Action, AgentState, step_agent
from topovln.world.geometry import N_SECTORS
from topovln.world.navgrid import NavGrid


@dataclass(frozen=True)
class ExplorationConfig:
    """How the house is explored before maps are built."""

    n_trajectories: int = 10
    """Exploration trajectories per house (paper: 10)."""
    waypoints_per_trajectory: int = 5
    """Waypoints each trajectory drives to, one after the other."""
    candidates: int = 16
    """Random candidates per waypoint; the one farthest from visited places is taken."""
    max_steps_per_waypoint: int = 600
    """A leg that has not arrived after this many actions is abandoned."""

    def __post_init__(self) -> None:
        for name in (
            "n_trajectories",
            "waypoints_per_trajectory",
            "candidates",
            "max_steps_per_waypoint",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"ExplorationConfig.{name}={getattr(self, name)!r}: must be >= 1")


@dataclass
class Trajectory:
    """Poses of one exploration run: positions [T, 2] and headings [T] (radians)."""

    positions: np.ndarray
    headings: np.ndarray
    waypoints: np.ndarray


def explore(
    grid: NavGrid, follower: ExpertFollower, rng: np.random.Generator, config: ExplorationConfig
) -> list[Trajectory]:
    """Run ``config.n_trajectories`` exploration trajectories; deterministic for ``rng``'s state."""
    visited = np.zeros((0, 2))
    out = []
    for _ in range(config.n_trajectories):
        start = grid.sample_navigable(rng, 1)[0]
        state = AgentState.from_steps(start[0], start[1], int(rng.integers(N_SECTORS)))
        positions, headings, waypoints = [state.position], [state.heading], []
        for _ in range(config.waypoints_per_trajectory):
            seen = np.concatenate([visited, np.array(positions)])
            goal = _farthest_candidate(grid, rng, seen, config.candidates)
            waypoints.append(goal)
            for _ in range(config.max_steps_per_waypoint):
                action = follower.act(state.position, state.heading, goal)
                if action == Action.STOP:
                    break
                state, _ = step_agent(state, action, grid)
                positions.append(state.position)
                headings.append(state.heading)
        traj = Trajectory(np.array(positions), np.array(headings), np.array(waypoints))
        visited = np.concatenate([visited, traj.positions])
        out.append(traj)
    return out


def _farthest_candidate(
    grid: NavGrid, rng: np.random.Generator, seen: np.ndarray, n: int
) -> np.ndarray:
    cands = grid.sample_navigable(rng, n)
    # Subsample what was seen: the nearest-distance only needs a coarse cover.
    ref = seen[:: max(1, len(seen) // 2000)]
    d = np.linalg.norm(cands[:, None, :] - ref[None, :, :], axis=-1).min(axis=1)
    return cands[int(np.argmax(d))]
