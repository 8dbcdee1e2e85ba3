"""The expert that follows a plan of map nodes: which nodes the agent has reached, and the expert
follower's action towards the first one it has not. Shared by every task env that executes plans
(``PlanFollowEnv``'s labels, ``VLNEnv``'s expert controller).

Example:
    >>> expert = PlanExpert(ExpertPlanner(grid, ExpertConfig()), reach_radius=0.5)
    >>> expert.reset(plan_xy)                 # [L, 2] node positions, node 0 = the start
    >>> expert.mark_reached(position)
    >>> expert.action(position, heading)      # towards the first node not reached, STOP at the end
"""

from __future__ import annotations

import numpy as np

from topovln.expert import ExpertFollower, ExpertPlanner, path_length
from topovln.sim import Action


class PlanExpert:
    """Plan-following expert over one house's ``ExpertPlanner``.

    A node counts as reached once the agent is within ``reach_radius`` (path distance) of it;
    ``reach_radius`` must be at least the planner's ``stop_radius``, or the follower would stop at
    an intermediate node.
    """

    def __init__(self, planner: ExpertPlanner, reach_radius: float):
        if reach_radius < planner.config.stop_radius:
            raise ValueError(
                f"PlanExpert: reach_radius={reach_radius} must be >= the expert's stop_radius="
                f"{planner.config.stop_radius}, or it would stop at an intermediate node"
            )
        self.planner = planner
        self.follower = ExpertFollower(planner)
        self.reach_radius = reach_radius
        self.positions = np.zeros((0, 2))
        self.reached: set[int] = set()

    def reset(self, positions: np.ndarray) -> None:
        """Follow the plan with node positions ``positions`` [L, 2] (node 0 is the start)."""
        self.positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        self.reached = set()

    @property
    def length(self) -> int:
        return len(self.positions)

    def path_distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """The expert's path length (m) from ``a`` to ``b``."""
        return path_length(self.planner.shortest_path(a, b))

    def mark_reached(self, position: np.ndarray) -> int:
        """Mark the nodes (after the start) within reach of ``position``; returns how many are."""
        for node in range(1, self.length):
            if node in self.reached:
                continue
            if np.linalg.norm(self.positions[node] - position) > self.reach_radius:
                continue  # the path distance is at least the straight-line one
            if self.path_distance(position, self.positions[node]) <= self.reach_radius:
                self.reached.add(node)
        return len(self.reached)

    def first_unreached(self, start: int = 1) -> int:
        """The first node from ``start`` on that is not reached (``length`` once all are)."""
        k = start
        while k < self.length and k in self.reached:
            k += 1
        return k

    def action(self, position: np.ndarray, heading: float, start: int = 1) -> Action:
        """The follower's action towards the first node from ``start`` on not reached yet (the
        final node last: it STOPs there)."""
        target = start
        while target < self.length - 1 and target in self.reached:
            target += 1
        return self.follower.act(position, heading, self.positions[min(target, self.length - 1)])
