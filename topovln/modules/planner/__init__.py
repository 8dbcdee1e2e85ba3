"""Topological planners: the cross-modal transformer (CMTP and stop variants) and a GNN baseline.

>>> cfg = PlannerConfig.preset("cpu", variant="cmtp")
>>> model = build_planner(cfg, seed=0)
"""

from topovln.modules.planner.baseline_gnn import GNNPlanner, GoalOutput
from topovln.modules.planner.batch import PLAN_START, PLAN_TARGET, PlannerInputs
from topovln.modules.planner.cmtp import CMTP, Context, StepOutput, TeacherForcedOutput
from topovln.modules.planner.config import VARIANTS, PlannerConfig
from topovln.modules.planner.factory import build_planner, param_groups
from topovln.modules.planner.module import PlannerModule

__all__ = [
    "CMTP",
    "GNNPlanner",
    "GoalOutput",
    "Context",
    "PLAN_START",
    "PLAN_TARGET",
    "PlannerConfig",
    "PlannerInputs",
    "PlannerModule",
    "StepOutput",
    "TeacherForcedOutput",
    "VARIANTS",
    "build_planner",
    "param_groups",
]
