"""TorchRL environments over the simulator: navigation, plan following, instruction following."""

from topovln.envs.factory import EnvPoolConfig, make_batched_env
from topovln.envs.nav import NavEnv, NavEnvConfig

__all__ = ["EnvPoolConfig", "NavEnv", "NavEnvConfig", "make_batched_env"]
