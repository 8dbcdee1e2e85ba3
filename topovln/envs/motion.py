"""Running per-episode motion statistics shared by the task envs (float values, reset per
episode): steps, path_length (m, Euclidean), collisions, oscillations (a turn right after the
opposite turn) and reversals (a FORWARD more than 90 degrees away from the previous FORWARD).

Example:
    >>> motion = MotionStats()
    >>> motion.update(Action.FORWARD, (0.0, 0.0), (0.25, 0.0), heading=0.0, collided=False)
    >>> motion.values["path_length"]
    0.25
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from topovln.sim import Action
from topovln.world.geometry import N_SECTORS, sector_distance, yaw_to_sector

MOTION_METRICS = ("steps", "path_length", "collisions", "oscillations", "reversals")
_TURNS = {Action.TURN_LEFT: Action.TURN_RIGHT, Action.TURN_RIGHT: Action.TURN_LEFT}


class MotionStats:
    """Accumulates ``MOTION_METRICS`` over the steps of one episode."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.values = dict.fromkeys(MOTION_METRICS, 0.0)
        self._last_action: Action | None = None
        self._last_forward: int | None = None

    def update(
        self,
        action: Action,
        before: Sequence[float],
        after: Sequence[float],
        heading: float,
        collided: bool,
    ) -> None:
        """One step: ``action`` moved the agent from ``before`` to ``after`` (x, y), now facing
        ``heading``."""
        m = self.values
        m["steps"] += 1
        m["path_length"] += math.hypot(after[0] - before[0], after[1] - before[1])
        m["collisions"] += float(collided)
        if self._last_action is not None and _TURNS.get(action) == self._last_action:
            m["oscillations"] += 1
        self._last_action = action
        if action == Action.FORWARD:
            sector = yaw_to_sector(heading)
            if (
                self._last_forward is not None
                and sector_distance(sector, self._last_forward) > N_SECTORS // 4
            ):
                m["reversals"] += 1
            self._last_forward = sector
