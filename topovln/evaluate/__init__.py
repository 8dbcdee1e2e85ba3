"""Evaluation: navigation metrics with intervals, and the planner in isolation (Table 1)."""

from topovln.evaluate.metrics import episode_metrics, summarize, wilson_interval
from topovln.evaluate.planner import PlannerEvalConfig, PlannerModelEntry, evaluate_planners

__all__ = [
    "PlannerEvalConfig",
    "PlannerModelEntry",
    "episode_metrics",
    "evaluate_planners",
    "summarize",
    "wilson_interval",
]
