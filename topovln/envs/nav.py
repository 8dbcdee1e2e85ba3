"""``NavEnv``: the low-level navigation environment, a TorchRL ``EnvBase`` over the simulator.

The agent sees a 360 degree RGB-D panorama in the fixed global orientation and its heading; the
privileged ``("state", ...)`` entries (position, heading) are there for experts and metrics.
Actions are VLN-CE's: STOP=0, FORWARD=1 (0.25 m), TURN_LEFT=2, TURN_RIGHT=3 (15 degrees). A turn
changes no pixel of the panorama (fixed orientation), so it costs no render.

Task environments (plan following ``PlanFollowEnv``, instruction following ``VLNEnv``) subclass
``NavEnv`` and override the hooks ``_task_reset`` (choose the start pose and set up the episode;
``_use_house`` switches houses), ``_task_observation`` (extra entries), ``_task_step`` (reward and
termination) and ``_task_specs`` (their spec entries).

Example:
    >>> from torchrl.envs.utils import check_env_specs
    >>> env = NavEnv(scene_seed=0)
    >>> check_env_specs(env)
    >>> td = env.rollout(10)            # random actions
    >>> td["next", "obs", "rgb"].shape
    torch.Size([10, 64, 192, 3])
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from topovln import keys
from topovln.sim import Action, AgentState, SimConfig, Simulator
from topovln.world import House, NavGrid, generate_house
from topovln.world.geometry import N_SECTORS


@dataclass(frozen=True)
class NavEnvConfig:
    """Configuration of :class:`NavEnv`."""

    sim: SimConfig = field(default_factory=SimConfig)
    """Renderer, cache and kinematics."""
    max_steps: int = 500
    """Episodes are truncated after this many actions (VLN-CE: 500)."""
    grid_cell: float = 0.05
    """Navigation grid resolution (m)."""
    agent_radius: float = 0.18
    """Agent radius (m): obstacles are inflated by it."""

    def __post_init__(self) -> None:
        if self.max_steps < 1:
            raise ValueError(f"NavEnvConfig.max_steps={self.max_steps!r}: must be >= 1")
        if self.grid_cell <= 0 or self.agent_radius < 0:
            raise ValueError(
                f"NavEnvConfig: grid_cell={self.grid_cell!r} must be > 0 and "
                f"agent_radius={self.agent_radius!r} >= 0"
            )


class NavEnv(EnvBase):
    """Navigation in one house. Give ``scene_seed`` (a generated house) or ``house``."""

    batch_locked = True

    def __init__(
        self,
        scene_seed: int | None = None,
        house: House | None = None,
        config: NavEnvConfig | None = None,
        seed: int | None = None,
        device: str | torch.device = "cpu",
    ):
        if (scene_seed is None) == (house is None):
            raise ValueError("NavEnv: give exactly one of scene_seed and house")
        super().__init__(device=device, batch_size=torch.Size([]))
        self.config = config or NavEnvConfig()
        self._scenes: dict[int, tuple[House, NavGrid, Simulator]] = {}
        self.state: AgentState | None = None
        self._pano = None
        self._pano_xy: tuple[float, float] | None = None
        self._use_house(house if house is not None else generate_house(scene_seed))
        self._steps = 0
        self._rng = np.random.default_rng(seed)
        self._make_specs()

    # --- specs --------------------------------------------------------------------------------

    def _make_specs(self) -> None:
        h, w = self.config.sim.pano.height, self.config.sim.pano.width
        obs = {
            "rgb": Bounded(0, 255, shape=(h, w, 3), dtype=torch.uint8),
            "depth": Unbounded(shape=(h, w, 1), dtype=torch.float32),
            "heading": Bounded(0.0, 2 * math.pi, shape=(1,), dtype=torch.float32),
        }
        if self.config.sim.pano.semantic:
            obs["semantic"] = Unbounded(shape=(h, w), dtype=torch.int64)
        self.observation_spec = Composite(
            obs=Composite(obs),
            state=Composite(
                position=Unbounded(shape=(2,), dtype=torch.float32),
                heading=Bounded(0.0, 2 * math.pi, shape=(1,), dtype=torch.float32),
            ),
            collision=Categorical(2, shape=(1,), dtype=torch.bool),
            **self._task_specs(),
        )
        self.action_spec = Categorical(len(Action), shape=(), dtype=torch.int64)
        self.reward_spec = Unbounded(shape=(1,), dtype=torch.float32)
        self.done_spec = Composite(
            done=Categorical(2, shape=(1,), dtype=torch.bool),
            terminated=Categorical(2, shape=(1,), dtype=torch.bool),
            truncated=Categorical(2, shape=(1,), dtype=torch.bool),
        )

    def _use_house(self, house: House) -> None:
        """Make ``house`` the scene of the next episode; task envs whose episodes change houses
        call it from ``_task_reset``. Each house's grid and simulator are built once and kept."""
        if house.seed not in self._scenes:
            grid = NavGrid.from_scene(house, self.config.grid_cell, self.config.agent_radius)
            self._scenes[house.seed] = (house, grid, Simulator(house, self.config.sim, grid))
        self.house, self.grid, self.sim = self._scenes[house.seed]
        self._pano_xy = None  # the same position in another house is another panorama

    # --- task hooks (override in task environments) -------------------------------------------

    def _task_specs(self) -> dict[str, Any]:
        """Extra observation spec entries of the task."""
        return {}

    def _task_reset(self, tensordict: TensorDictBase | None) -> AgentState:
        """Start pose of the episode: the pose given in the reset tensordict, else random."""
        pose = None if tensordict is None else tensordict.get("state", None)
        if pose is not None and "position" in pose.keys():
            xy = pose["position"].reshape(-1)[:2].double().cpu().numpy()
            heading = float(pose.get("heading", torch.zeros(1)).reshape(-1)[0])
            return self._checked_pose(xy, heading)
        xy = self.grid.sample_navigable(self._rng, 1)[0]
        return AgentState.from_steps(xy[0], xy[1], int(self._rng.integers(N_SECTORS)))

    def _task_observation(self) -> dict[str, Any]:
        """Extra observation entries of the task after a reset or a step."""
        return {}

    def _task_step(self, action: Action, collided: bool) -> tuple[float, bool]:
        """(reward, terminated) of a step; the plain navigation task ends on STOP."""
        return 0.0, action == Action.STOP

    # --- EnvBase -------------------------------------------------------------------------------

    def _checked_pose(self, xy: np.ndarray, heading: float) -> AgentState:
        if not np.all(np.isfinite(xy)) or not self.grid.is_navigable(xy):
            raise ValueError(
                f"NavEnv reset: position {tuple(np.round(xy, 3))} is not navigable in "
                f"{self.house.name} (inside a wall or furniture, or off the floor)"
            )
        try:
            return AgentState(float(xy[0]), float(xy[1]), heading)
        except ValueError as e:
            raise ValueError(f"NavEnv reset: {e}") from None

    def _observe(self, collided: bool) -> TensorDict:
        xy = (self.state.x, self.state.y)
        if self._pano_xy != xy:  # a turn keeps the position: reuse the panorama
            self._pano, self._pano_xy = self.sim.render(np.array(xy)), xy
        obs = {
            # Copies: the simulator's arrays are read-only views shared with its render cache.
            "rgb": torch.tensor(self._pano.rgb),
            "depth": torch.tensor(self._pano.depth),
            "heading": torch.tensor([self.state.heading], dtype=torch.float32),
        }
        if self._pano.semantic is not None:
            obs["semantic"] = torch.from_numpy(self._pano.semantic.astype(np.int64))
        out = {
            "obs": obs,
            "state": {
                "position": torch.tensor(xy, dtype=torch.float32),
                "heading": torch.tensor([self.state.heading], dtype=torch.float32),
            },
            keys.COLLISION: torch.tensor([collided]),
            **self._task_observation(),
        }
        return TensorDict(out, batch_size=[], device=self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        self.state = self._task_reset(tensordict)
        self._steps = 0
        td = self._observe(collided=False)
        false = torch.zeros(1, dtype=torch.bool)
        td.update({"done": false, "terminated": false.clone(), "truncated": false.clone()})
        return td

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        raw = tensordict.get(keys.ACTION)
        if raw.numel() != 1:
            raise ValueError(f"NavEnv step: expected one action, got shape {list(raw.shape)}")
        value = int(raw.reshape(-1)[0])
        if not 0 <= value < len(Action):
            raise ValueError(
                f"NavEnv step: action {value} out of range; expected 0..{len(Action) - 1} "
                f"({', '.join(f'{a.name}={a.value}' for a in Action)})"
            )
        action = Action(value)
        self.state, collided = self.sim.step(self.state, action)
        self._steps += 1
        reward, terminated = self._task_step(action, collided)
        truncated = (not terminated) and self._steps >= self.config.max_steps
        td = self._observe(collided)
        td.update(
            {
                keys.REWARD: torch.tensor([reward], dtype=torch.float32),
                "terminated": torch.tensor([terminated]),
                "truncated": torch.tensor([truncated]),
                "done": torch.tensor([terminated or truncated]),
            }
        )
        return td

    def _set_seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(seed)
