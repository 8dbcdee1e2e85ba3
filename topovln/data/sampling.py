"""Episode paths in R2R's manner, and the expert's ground-truth run along each.

A path joins a start and a goal in different rooms whose geodesic distance lies in a range; the
reference path is the expert's (wall-penalised) shortest path, resampled to equal steps of at
most ``reference_step`` metres as VLN-CE's reference paths are; the start heading is a random
multiple of 15 degrees. The ground truth is the expert follower driven from the start pose to
the goal with the simulator's discrete actions (no rendering).

Coordinates are rounded to ``DECIMALS`` places (0.1 mm) where they are made, so what is written
to disk is exactly what the build computed with.

Example:
    >>> sampler = PathSampler(house, grid, planner, config)               # doctest: +SKIP
    >>> p = sampler.sample(np.random.default_rng(0))                      # doctest: +SKIP
    >>> p.ground_truth.actions[-1]                                        # doctest: +SKIP
    0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topovln.data.config import DatasetConfig
from topovln.data.episode import GroundTruth
from topovln.expert import ExpertFollower, ExpertPlanner
from topovln.sim.kinematics import Action, AgentState, step_agent
from topovln.world import House, NavGrid
from topovln.world.geometry import N_SECTORS
from topovln.world.navgrid import FIELD_SLACK

DECIMALS = 4
GOAL_CANDIDATES = 16  # goal cells tried per start point
# Goal cells are preselected with NavGrid's field slack, then checked with the exact geodesic.


def rounded(xy: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(xy, dtype=np.float64), DECIMALS) + 0.0


def resample_path(path: np.ndarray, max_step: float) -> np.ndarray:
    """Points at equal arc-length steps of at most ``max_step`` along the polyline ``path``
    (N, 2), both end points included exactly."""
    path = np.asarray(path, dtype=np.float64)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    n = max(1, int(np.ceil(cum[-1] / max_step - 1e-9)))
    s = np.linspace(0.0, cum[-1], n + 1)
    out = np.stack([np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])], axis=-1)
    out[0], out[-1] = path[0], path[-1]
    return out


@dataclass(frozen=True)
class SampledPath:
    """One reference path with its start pose and the expert's run (world frame)."""

    start: np.ndarray
    heading_steps: int
    goal: np.ndarray
    reference: np.ndarray
    geodesic: float
    ground_truth: GroundTruth


class PathSampler:
    """Draws episode paths in one house."""

    def __init__(self, house: House, grid: NavGrid, planner: ExpertPlanner, config: DatasetConfig):
        self.house, self.grid, self.planner, self.config = house, grid, planner, config
        self.follower = ExpertFollower(planner)

    def _room(self, xy: np.ndarray) -> int | None:
        room = self.house.room_at(float(xy[0]), float(xy[1]))
        return None if room is None else room.id

    def sample(self, rng: np.random.Generator) -> SampledPath:
        """A new path; raises ``ValueError`` when ``config.sample_tries`` start points give
        none (the house is too small for the geodesic range, for instance)."""
        cfg, grid = self.config, self.grid
        for _ in range(cfg.sample_tries):
            start = rounded(grid.sample_navigable(rng, 1)[0])
            start_room = self._room(start)
            if start_room is None or not grid.is_navigable(start):
                continue
            field = grid.distance_field(start)
            cells = np.argwhere(
                np.isfinite(field)
                & (field >= cfg.min_geodesic)
                & (field <= cfg.max_geodesic * FIELD_SLACK)
            )
            if not len(cells):
                continue
            picks = cells[rng.integers(len(cells), size=GOAL_CANDIDATES)]
            jitter = rng.uniform(-0.49, 0.49, size=(GOAL_CANDIDATES, 2)) * grid.cell
            for goal in rounded(grid.to_world(picks) + jitter):
                goal_room = self._room(goal)
                if goal_room is None or goal_room == start_room or not grid.is_navigable(goal):
                    continue
                # From the goal to the start first: that reuses the start's distance field.
                geodesic = grid.geodesic_distance(goal, start)
                if not cfg.min_geodesic <= geodesic <= cfg.max_geodesic * FIELD_SLACK:
                    continue
                # Both directions' paths bound the true geodesic from above: keep the shorter.
                geodesic = min(geodesic, grid.geodesic_distance(start, goal))
                if not cfg.min_geodesic <= geodesic <= cfg.max_geodesic:
                    continue
                heading_steps = int(rng.integers(N_SECTORS))
                path = self.planner.shortest_path(start, goal)
                truth = self.expert_run(start, heading_steps, goal)
                if truth is None:
                    break  # the expert could not reach this goal: draw a new start
                return SampledPath(
                    start=start,
                    heading_steps=heading_steps,
                    goal=goal,
                    reference=rounded(resample_path(path, cfg.reference_step)),
                    geodesic=round(geodesic, DECIMALS),
                    ground_truth=truth,
                )
        raise ValueError(
            f"house seed {self.house.seed}: no episode path after {cfg.sample_tries} start "
            f"points (start and goal in different rooms, geodesic {cfg.min_geodesic}-"
            f"{cfg.max_geodesic} m); lower min_geodesic or use larger houses"
        )

    def expert_run(
        self, start: np.ndarray, heading_steps: int, goal: np.ndarray
    ) -> GroundTruth | None:
        """The expert follower's actions from the start pose until it stops, and where each is
        taken; None when it does not stop within ``goal_radius`` of the goal in
        ``max_expert_steps`` actions."""
        sim = self.config.sim
        state = AgentState.from_steps(start[0], start[1], heading_steps)
        locations, actions = [], []
        for _ in range(self.config.max_expert_steps):
            action = self.follower.act(state.position, state.heading, goal)
            locations.append(tuple(rounded(state.position).tolist()))
            actions.append(int(action))
            if action == Action.STOP:
                break
            state, _ = step_agent(
                state,
                action,
                self.grid,
                forward=sim.forward_m,
                turn_deg=sim.turn_deg,
                sliding=sim.sliding,
            )
        else:
            return None
        if np.linalg.norm(state.position - goal) > self.config.goal_radius:
            return None
        return GroundTruth(tuple(locations), tuple(actions))
