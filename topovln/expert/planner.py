"""Grid shortest paths for the expert: A*-quality paths on the navigation grid with a wall penalty.

The expert keeps away from walls the way a careful robot would: every grid step costs its L2
length times ``1 + wall_penalty * closeness``, where closeness falls linearly from 1 at an
obstacle to 0 at ``penalty_radius`` metres from it. Paths are found with scikit-image's minimum
cost path search (Dijkstra over the 8-connected grid) rooted at the goal, so one search serves
every query towards the same goal (the expert asks one per env step), and the last few paths
are kept: in one env step the plan-following labels and the follower ask for the same path, and
about half of an expert's steps are turns in place, whose path is the one of the step before.

Example:
    >>> from topovln.world import generate_house, NavGrid
    >>> grid = NavGrid.from_house(generate_house(0))
    >>> planner = ExpertPlanner(grid)
    >>> a, b = grid.sample_navigable(np.random.default_rng(0), 2)
    >>> path = planner.shortest_path(a, b)          # (N, 2) world xy, path[0] ~ a, path[-1] ~ b
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage
from skimage.graph import MCP_Geometric

from topovln.world.navgrid import NavGrid

SNAP_RADIUS = 0.3  # metres
_PATHS_KEPT = 4  # recent (start, goal) paths: a step's label and action queries, and its turns


@dataclass(frozen=True)
class ExpertConfig:
    """Cost model and look-ahead of the expert."""

    wall_penalty: float = 4.0
    """Extra cost factor for a step right next to an obstacle (0 disables the penalty)."""
    penalty_radius: float = 0.4
    """Distance (m) from an obstacle within which steps are penalised."""
    lookahead: float = 1.0
    """Path distance (m) to the expert waypoint (paper appendix: fixed look-ahead)."""
    stop_radius: float = 0.3
    """The follower stops once this close (m) to its goal."""
    field_cache: int = 64
    """How many goal-rooted cost fields to keep (one per recent goal)."""

    def __post_init__(self) -> None:
        for name in ("wall_penalty", "penalty_radius", "stop_radius"):
            if getattr(self, name) < 0:
                raise ValueError(f"ExpertConfig.{name}={getattr(self, name)!r}: must be >= 0")
        if self.lookahead <= 0:
            raise ValueError(f"ExpertConfig.lookahead={self.lookahead!r}: must be > 0")
        if self.field_cache < 1:
            raise ValueError(f"ExpertConfig.field_cache={self.field_cache!r}: must be >= 1")


class _GoalField:
    """Cumulative cost from every cell to one goal cell, and the traceback to follow it."""

    def __init__(self, costs: np.ndarray, goal: tuple[int, int]):
        self.mcp = MCP_Geometric(costs, fully_connected=True)
        self.cumulative, _ = self.mcp.find_costs([goal])
        self.goal = goal

    def cells_to_goal(self, start: tuple[int, int]) -> np.ndarray:
        """Cells from ``start`` to the goal, inclusive ([K, 2] row, col)."""
        # traceback() lists the search's origin (the goal) first and `start` last.
        return np.asarray(self.mcp.traceback(start), dtype=np.int64)[::-1]


class ExpertPlanner:
    """Shortest (wall-penalised) paths and expert waypoints on a :class:`NavGrid`."""

    def __init__(self, grid: NavGrid, config: ExpertConfig | None = None):
        self.grid = grid
        self.config = config or ExpertConfig()
        clearance = ndimage.distance_transform_edt(grid.free) * grid.cell
        closeness = np.clip(1.0 - clearance / max(self.config.penalty_radius, 1e-9), 0.0, 1.0)
        if self.config.penalty_radius == 0:
            closeness[:] = 0.0
        self.costs = np.where(grid.free, 1.0 + self.config.wall_penalty * closeness, np.inf)
        self._fields: OrderedDict[tuple[int, int], _GoalField] = OrderedDict()
        self._paths: OrderedDict[bytes, np.ndarray] = OrderedDict()

    def _field(self, goal_xy: np.ndarray) -> _GoalField:
        goal = self._cell(goal_xy, "goal")
        return _cached(
            self._fields, goal, lambda: _GoalField(self.costs, goal), self.config.field_cache
        )

    def _cell(self, xy: np.ndarray, what: str) -> tuple[int, int]:
        """Grid cell of ``xy``; a point just off navigable space (within ``SNAP_RADIUS``, e.g. a
        node recorded at a wall's inflation margin) is moved to the nearest navigable cell."""
        xy = np.asarray(xy, dtype=np.float64)
        ij = tuple(int(v) for v in self.grid.to_cell(xy))
        ny, nx = self.grid.free.shape
        if 0 <= ij[0] < ny and 0 <= ij[1] < nx and self.grid.free[ij]:
            return ij
        snapped = self.grid.snap(xy)
        if np.linalg.norm(snapped - xy) > SNAP_RADIUS:
            raise ValueError(f"expert: {what} {tuple(np.round(xy, 3))} is not navigable")
        return tuple(int(v) for v in self.grid.to_cell(snapped))

    def cost_to_goal(self, xy: np.ndarray, goal: np.ndarray) -> float:
        """Wall-penalised path cost from ``xy`` to ``goal`` (inf when unreachable)."""
        return float(self._field(goal).cumulative[self._cell(xy, "position")])

    def shortest_path(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Polyline [N, 2] (world xy) from ``start`` to ``goal``; exact end points included.

        Raises ``ValueError`` when the goal cannot be reached from the start. The polyline is
        read-only: it may be returned again for the same ends.
        """
        start = np.asarray(start, dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        key = start.tobytes() + goal.tobytes()
        return _cached(self._paths, key, lambda: self._shortest_path(start, goal), _PATHS_KEPT)

    def _shortest_path(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The polyline, computed (read-only, as the cache hands it out again)."""
        field = self._field(goal)
        s = self._cell(start, "start")
        if not np.isfinite(field.cumulative[s]):
            raise ValueError(
                f"expert: no path from {tuple(np.round(start, 2))} to {tuple(np.round(goal, 2))}"
            )
        cells = field.cells_to_goal(s)
        pts = self.grid.to_world(cells)
        pts[0] = start
        pts[-1] = goal
        path = _simplify(pts)
        path.flags.writeable = False
        return path

    def waypoint(
        self, position: np.ndarray, subgoal: np.ndarray, lookahead: float | None = None
    ) -> tuple[np.ndarray, float]:
        """The expert waypoint and its path distance from ``position`` (paper appendix B.2).

        The waypoint is the farthest point of the path to ``subgoal`` whose distance along the
        path is at most ``lookahead``; when the subgoal is closer than that, it is the subgoal.
        """
        lookahead = self.config.lookahead if lookahead is None else lookahead
        path = self.shortest_path(position, subgoal)
        return point_along(path, lookahead)


def path_length(path: np.ndarray) -> float:
    """Length (m) of a polyline."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


def point_along(path: np.ndarray, distance: float) -> tuple[np.ndarray, float]:
    """The point ``distance`` metres along ``path`` (its end when shorter) and its distance."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if distance >= cum[-1]:
        return path[-1].copy(), float(cum[-1])
    i = int(np.searchsorted(cum, distance, side="right")) - 1
    t = (distance - cum[i]) / max(seg[i], 1e-12)
    return path[i] + t * (path[i + 1] - path[i]), float(distance)


def _cached(cache: OrderedDict, key, make: Callable[[], Any], size: int) -> Any:
    """``cache[key]``, made by ``make()`` when missing; the least recently used of more than
    ``size`` entries is dropped."""
    value = cache.get(key)
    if value is None:
        value = cache[key] = make()
        if len(cache) > size:
            cache.popitem(last=False)
    else:
        cache.move_to_end(key)
    return value


def _simplify(pts: np.ndarray) -> np.ndarray:
    """Drop interior points where the direction does not change (grid staircase runs)."""
    if len(pts) <= 2:
        return pts
    d = np.diff(pts, axis=0)
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    turn = np.abs(d[1:, 0] * d[:-1, 1] - d[1:, 1] * d[:-1, 0]) > 1e-6
    turn |= (d[1:] * d[:-1]).sum(axis=1) < 0
    keep = np.concatenate([[True], turn, [True]])
    return pts[keep]
