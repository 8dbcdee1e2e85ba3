"""The controller policy: Algorithm 1 of the paper as a TensorDictSequential, batched.

One call is one env step for every env of the batch ([B] or [B, T] leading dims):

1. ``SubgoalLocaliser``: gather o_{k-1}, o_k from ``("plan", "pano")`` by ``("plan", "k")``, build
   o_curr from the RGB-D observation, run C_high. Where rho <= d and k < length the subgoal is
   consumed (k <- k + 1) and C_high is re-run with the next subgoal in the same step (Algorithm 1
   acts on no such step; re-running keeps one action per env step), at most
   ``config.max_advances`` times. k == length means the plan is finished.
2. ``StubbornnessBias`` with ``("ctrl", "phi_prev")``.
3. C_low -> ``"action"`` (also reading and writing the keys its ``reads`` / ``writes`` name: the
   clearance C_low reads the depth, the remembering one its ``("ctrl", "bumps")`` and
   ``("ctrl", "walked")`` too).
4. ``PlanFinisher``: STOP where the plan is finished; writes the new ``("ctrl", "phi_prev")``.

State: the policy reads ``("plan", "k")`` (current subgoal index into the plan, 1 at reset) and
`keys.CONTROLLER_STATE`: ``("ctrl", "phi_prev")`` (argmax of the last biased phi, -1 at reset)
and ``("ctrl", "bumps")`` / ``("ctrl", "walked")`` (C_low's memory of collisions and whether its
last action was FORWARD, 0 at reset), and writes the new values
back to the same keys. Carrying them to the next step is the env's part: it declares them
(int64) in its observation spec and state spec, sets them at reset, and copies them from the
input tensordict into its ``"next"`` output. An env that does not can be wrapped in
``TransformedEnv(env, controller_state_primer())``, which does exactly that (a ``Collector`` built
with ``auto_register_policy_transforms=True`` adds it by itself).

Plan panoramas ``("plan", "pano")`` are float32 [..., Kmax, H, W, 4]: RGB / 255 and depth /
``config.depth_scale``, the normalisation `panorama_input` gives the observation; node 0 is where
the plan starts and ``("plan", "length")`` counts the valid nodes.

Example:
    >>> cfg = ControllerConfig.preset("cpu")
    >>> policy = build_controller_policy(cfg, HighLevelController(cfg).eval())
    >>> td = policy(td)  # reads obs, plan, state; writes action, ctrl/*, plan/k
"""

from __future__ import annotations

import math
from dataclasses import replace

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Unbounded
from torchrl.envs.transforms import TensorDictPrimer

from topovln.envs.nav import NavEnvConfig
from topovln.keys import (
    ACTION,
    CONTROLLER_STATE,
    CTRL_PHI_BIASED,
    CTRL_PHI_LOGITS,
    CTRL_PHI_PREV,
    CTRL_RHO,
    OBS_DEPTH,
    OBS_HEADING,
    OBS_RGB,
    PLAN_K,
    PLAN_LENGTH,
    PLAN_PANO,
)
from topovln.modules.controller import (
    ControllerConfig,
    LowLevelController,
    StubbornnessBias,
    build_low_level,
    ensembled,
    panorama_input,
)
from topovln.sim.kinematics import Action
from topovln.world.geometry import N_SECTORS


def controller_state_primer() -> TensorDictPrimer:
    """Declares and carries the controller state: k = 1 and `CONTROLLER_STATE`'s values at
    reset, then copied."""
    state = {PLAN_K: ((1,), 1), **CONTROLLER_STATE}
    return TensorDictPrimer(
        {key: Unbounded(shape=shape, dtype=torch.int64) for key, (shape, _) in state.items()},
        default_value={key: fill for key, (_, fill) in state.items()},
        expand_specs=True,
    )


class SubgoalLocaliser(nn.Module):
    """Steps (a)-(c) of the policy: panoramas -> C_high -> consume reached subgoals.

    ``forward(rgb, depth, plan_pano, plan_length, k) -> (phi_logits, rho, k)``; envs whose plan is
    finished (k == length) are not evaluated and get zero phi_logits and rho.
    """

    def __init__(self, c_high: nn.Module, config: ControllerConfig):
        super().__init__()
        self.c_high = c_high
        self.depth_scale = config.depth_scale
        self.threshold = config.localisation_threshold
        self.max_advances = config.max_advances

    def forward(
        self,
        rgb: torch.Tensor,
        depth: torch.Tensor,
        plan_pano: torch.Tensor,
        plan_length: torch.Tensor,
        k: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        batch = k.shape[:-1]
        n = math.prod(batch)
        pano = plan_pano.reshape(n, *plan_pano.shape[-4:])
        length, k = plan_length.reshape(n), k.reshape(n).clone()
        self._check(length, k, pano.shape[1])
        o_curr = panorama_input(rgb, depth, self.depth_scale).reshape(n, *pano.shape[-3:])
        phi_logits = o_curr.new_zeros(n, N_SECTORS)
        rho = o_curr.new_zeros(n)

        def evaluate(mask: torch.Tensor, k: torch.Tensor) -> None:
            idx = mask.nonzero().squeeze(-1)
            if idx.numel():
                kk = k[idx]
                logits, r = self.c_high(pano[idx, kk - 1], o_curr[idx], pano[idx, kk])
                phi_logits[idx], rho[idx] = logits.to(rho.dtype), r.squeeze(-1).to(rho.dtype)

        active = k < length
        evaluate(active, k)
        for _ in range(self.max_advances):
            reached = active & (rho <= self.threshold)
            if not reached.any():
                break
            k = torch.where(reached, k + 1, k)
            active = reached & (k < length)
            evaluate(active, k)
        return phi_logits.reshape(*batch, N_SECTORS), rho.reshape(*batch, 1), k.reshape(*batch, 1)

    @staticmethod
    def _check(length: torch.Tensor, k: torch.Tensor, k_max: int) -> None:
        if ((length < 1) | (length > k_max)).any():
            raise ValueError(
                f"SubgoalLocaliser: {PLAN_LENGTH} must be in 1..{k_max} (the plan panoramas' "
                f"node axis), got {length.tolist()}"
            )
        if ((k < 1) | (k > length)).any():
            raise ValueError(
                f"SubgoalLocaliser: {PLAN_K} must be in 1..{PLAN_LENGTH} (1 at reset), got "
                f"k={k.tolist()} for length={length.tolist()}"
            )


class PlanFinisher(nn.Module):
    """Step 4 of the policy: STOP where the plan is finished, remember argmax(phi') elsewhere.

    ``forward(action, phi_biased, phi_prev, k, length) -> (action, phi_prev)``; the action gets
    the leading dims of ``k`` plus ``action_shape``.
    """

    def __init__(self, action_shape: tuple[int, ...] = ()):
        super().__init__()
        if math.prod(action_shape) != 1:
            raise ValueError(
                f"PlanFinisher: action_shape={action_shape!r} must hold one action, e.g. () or (1,)"
            )
        self.action_shape = tuple(action_shape)

    def forward(
        self,
        action: torch.Tensor,
        phi_biased: torch.Tensor,
        phi_prev: torch.Tensor,
        k: torch.Tensor,
        length: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        finished = k >= length
        action = torch.where(finished.squeeze(-1), Action.STOP, action.reshape(finished.shape[:-1]))
        phi_prev = torch.where(finished, phi_prev, phi_biased.argmax(-1, keepdim=True))
        return action.reshape(*finished.shape[:-1], *self.action_shape), phi_prev

    def make_tensordict_primer(self) -> TensorDictPrimer:
        """The primer of the carried state (found by `torchrl.modules.get_primers_from_module`)."""
        return controller_state_primer()


def env_rig(nav: NavEnvConfig) -> dict[str, tuple[str, float]]:
    """The ControllerConfig fields of the camera rig and body radius (what the clearance C_low
    reads its depth with), each with the field of the env ``nav`` it must equal and its value."""
    pano = nav.sim.pano
    return {
        "camera_height": ("nav.sim.pano.camera_height", pano.camera_height),
        "vertical_fov_deg": ("nav.sim.pano.vertical_fov_deg", pano.vertical_fov_deg),
        "body_radius": ("nav.agent_radius", nav.agent_radius),
    }


def with_env_geometry(
    config: ControllerConfig, nav: NavEnvConfig, low_level: str | None = None
) -> ControllerConfig:
    """``config`` with the rig of the env ``nav`` (`env_rig`) and, where given, ``low_level`` as
    its C_low."""
    rig = {name: value for name, (_, value) in env_rig(nav).items()}
    return replace(config, low_level=low_level or config.low_level, **rig)


def build_controller_policy(
    config: ControllerConfig,
    c_high: nn.Module,
    c_low: LowLevelController | None = None,
    bias: nn.Module | None = None,
    action_shape: tuple[int, ...] = (),
) -> TensorDictSequential:
    """Algorithm 1 over ``c_high``; C_low defaults to ``config.low_level``, bias to sigma2;
    with ``config.rotation_ensemble`` > 1 (or ``config.mirror_ensemble``) C_high runs as a
    `RotationEnsemble`.

    ``c_high`` maps (o_prev, o_curr, o_k) [N, H, W, 4] to (phi_logits [N, 24], rho [N, 1]), like
    `HighLevelController`; put it in eval mode for rollouts (batch norm). ``action_shape`` is the
    per-env shape of the env's action spec: () for ``Categorical(4)``.
    """
    c_high = ensembled(c_high, config.rotation_ensemble, config.mirror_ensemble)
    c_low = build_low_level(config) if c_low is None else c_low
    bias = StubbornnessBias(config.sigma2) if bias is None else bias
    return TensorDictSequential(
        TensorDictModule(
            SubgoalLocaliser(c_high, config),
            in_keys=[OBS_RGB, OBS_DEPTH, PLAN_PANO, PLAN_LENGTH, PLAN_K],
            out_keys=[CTRL_PHI_LOGITS, CTRL_RHO, PLAN_K],
        ),
        TensorDictModule(
            bias, in_keys=[CTRL_PHI_LOGITS, CTRL_PHI_PREV], out_keys=[CTRL_PHI_BIASED]
        ),
        TensorDictModule(
            c_low,
            in_keys=[CTRL_PHI_BIASED, OBS_HEADING, *c_low.reads],
            out_keys=[ACTION, *c_low.writes],
        ),
        TensorDictModule(
            PlanFinisher(action_shape),
            in_keys=[ACTION, CTRL_PHI_BIASED, CTRL_PHI_PREV, PLAN_K, PLAN_LENGTH],
            out_keys=[ACTION, CTRL_PHI_PREV],
        ),
    )
