"""The expert low-level follower: turn towards the path, FORWARD when facing it, STOP at the goal.

Works in the 0.25 m / 15 degree action space. The target direction is the sector of the expert
waypoint a short look-ahead along the shortest path; when a forward step that way would collide
(the waypoint direction cuts a corner), the follower falls back to the free heading whose forward
step lowers the path cost to the goal the most, so it never stalls against a wall.

Example:
    >>> follower = ExpertFollower(planner)
    >>> action = follower.act(position, heading, goal)   # an Action (STOP, FORWARD, TURN_*)
"""

from __future__ import annotations

import math

import numpy as np

from topovln.expert.planner import ExpertPlanner, path_length, point_along
from topovln.sim.kinematics import Action
from topovln.world.geometry import FORWARD_M, N_SECTORS, SECTOR_RAD, sector_distance, yaw_to_sector

STOP, FORWARD, TURN_LEFT, TURN_RIGHT = (
    Action.STOP,
    Action.FORWARD,
    Action.TURN_LEFT,
    Action.TURN_RIGHT,
)


def turn_towards(heading_sector: int, target_sector: int) -> Action:
    """FORWARD when facing ``target_sector``, else the shorter turn (ties turn left)."""
    delta = (target_sector - heading_sector) % N_SECTORS
    if delta == 0:
        return FORWARD
    return TURN_LEFT if delta <= N_SECTORS // 2 else TURN_RIGHT


class ExpertFollower:
    """Privileged expert policy for point goals, used for exploration and as the DAgger expert."""

    def __init__(self, planner: ExpertPlanner, steer_lookahead: float = 0.5):
        self.planner = planner
        self.steer_lookahead = steer_lookahead

    def act(self, position: np.ndarray, heading: float, goal: np.ndarray) -> Action:
        position = np.asarray(position, dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        path = self.planner.shortest_path(position, goal)  # kept while neither end moves
        if path_length(path) <= self.planner.config.stop_radius:
            return STOP
        heading_sector = yaw_to_sector(heading)
        target = self._target_sector(position, path)
        if target is None or not self._forward_free(position, target):
            target = self._best_free_sector(position, goal, heading_sector)
            if target is None:
                return STOP
        return turn_towards(heading_sector, target)

    def _target_sector(self, position: np.ndarray, path: np.ndarray) -> int | None:
        wp, dist = point_along(path, self.steer_lookahead)
        if dist < 1e-6:
            return None
        d = wp - position
        return yaw_to_sector(math.atan2(d[1], d[0]))

    def _step_end(self, position: np.ndarray, sector: int) -> np.ndarray:
        yaw = sector * SECTOR_RAD
        return position + FORWARD_M * np.array([math.cos(yaw), math.sin(yaw)])

    def _forward_free(self, position: np.ndarray, sector: int) -> bool:
        return bool(self.planner.grid.segment_free(position, self._step_end(position, sector)))

    def _best_free_sector(
        self, position: np.ndarray, goal: np.ndarray, heading_sector: int
    ) -> int | None:
        here = self.planner.cost_to_goal(position, goal)
        best, best_cost = None, here
        # Scan from the current heading outwards so ties favour the smallest turn.
        order = sorted(range(N_SECTORS), key=lambda s: sector_distance(s, heading_sector))
        for s in order:
            if not self._forward_free(position, s):
                continue
            cost = self.planner.cost_to_goal(self._step_end(position, s), goal)
            if cost < best_cost - 1e-9:
                best, best_cost = s, cost
        return best
