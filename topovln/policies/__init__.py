"""TensorDictSequential policies: the controller (Algorithm 1) and DAgger mixing."""

from topovln.policies.controller import (
    PlanFinisher,
    SubgoalLocaliser,
    build_controller_policy,
    controller_state_primer,
    env_rig,
    with_env_geometry,
)
from topovln.policies.dagger import DaggerMixing, dagger_policy

__all__ = [
    "DaggerMixing",
    "PlanFinisher",
    "SubgoalLocaliser",
    "build_controller_policy",
    "controller_state_primer",
    "dagger_policy",
    "env_rig",
    "with_env_geometry",
]
