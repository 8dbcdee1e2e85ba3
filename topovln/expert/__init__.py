"""The privileged expert: wall-penalised grid paths, expert waypoints and a low-level follower."""

from topovln.expert.follower import (
    FORWARD,
    STOP,
    TURN_LEFT,
    TURN_RIGHT,
    ExpertFollower,
    turn_towards,
)
from topovln.expert.planner import ExpertConfig, ExpertPlanner, path_length, point_along

__all__ = [
    "ExpertConfig",
    "ExpertFollower",
    "ExpertPlanner",
    "FORWARD",
    "STOP",
    "TURN_LEFT",
    "TURN_RIGHT",
    "path_length",
    "point_along",
    "turn_towards",
]
