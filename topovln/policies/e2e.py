"""The end-to-end agents as policies: egocentric view -> Seq2Seq / CMA -> ``"action"``.

``build_e2e_policy(config, model)`` is a ``TensorDictSequential`` of

1. ``E2EActor``: the 90-degree egocentric view of ``("obs", "rgb" | "depth")`` by
   ``("obs", "heading")``, the instruction ``("instr", "tokens")``, the previous action and
   the GRU state -> ``("e2e", "logits")``, the greedy ``"action"`` and the new state;
2. (DAgger collection only) ``DaggerMixing``: the expert's action with probability beta;
3. ``RememberAction``: ``("e2e", "prev_action")`` = the action actually taken.

The recurrent state ``("e2e", "state")`` / ``("e2e", "prev_action")`` is carried by the env,
TorchRL's way: wrap it in ``TransformedEnv(env, e2e_state_primer(config))``, which declares both
keys, sets zeros / -1 at every (partial) reset and copies the policy's values to the next step.

Example:
    >>> env = TransformedEnv(vln_env, e2e_state_primer(cfg))
    >>> policy = build_e2e_policy(cfg, model.eval())
    >>> td = policy(env.reset())      # td["action"], td["e2e", "state"]
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Unbounded
from torchrl.envs.transforms import TensorDictPrimer

from topovln import keys
from topovln.modules.e2e import E2EConfig, egocentric_view
from topovln.policies.dagger import DaggerMixing


def e2e_state_primer(config: E2EConfig) -> TensorDictPrimer:
    """Declares and carries the agent's state: zeros and prev_action -1 at reset."""
    return TensorDictPrimer(
        {
            keys.E2E_STATE: Unbounded(shape=(config.state_layers, config.hidden)),
            keys.E2E_PREV_ACTION: Unbounded(shape=(1,), dtype=torch.int64),
        },
        default_value={keys.E2E_STATE: 0.0, keys.E2E_PREV_ACTION: -1},
        expand_specs=True,
    )


class E2EActor(nn.Module):
    """``forward(rgb, depth, heading, tokens, state, prev_action) -> (logits, action, state)``
    for one step of a batch of envs [..., ...]."""

    def __init__(self, config: E2EConfig, model: nn.Module):
        super().__init__()
        self.config, self.model = config, model

    def forward(
        self,
        rgb: torch.Tensor,
        depth: torch.Tensor,
        heading: torch.Tensor,
        tokens: torch.Tensor,
        state: torch.Tensor,
        prev_action: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        lead = heading.shape[:-1]
        view = egocentric_view(rgb, depth, heading, self.config.depth_scale)
        n = max(lead.numel(), 1)
        logits, new_state = self.model(
            view.reshape(n, 1, *view.shape[-3:]),
            tokens.reshape(n, -1),
            prev_action.reshape(n, 1),
            state.reshape(n, *state.shape[-2:]),
        )
        logits = logits.reshape(*lead, -1)
        return logits, logits.argmax(-1), new_state.reshape(state.shape)


class RememberAction(nn.Module):
    """``forward(action [...]) -> prev_action [..., 1]``."""

    def forward(self, action: torch.Tensor) -> torch.Tensor:
        return action.unsqueeze(-1).to(torch.int64)


def build_e2e_policy(
    config: E2EConfig, model: nn.Module, mixing: DaggerMixing | None = None
) -> TensorDictSequential:
    """The agent's policy (``mixing``: DAgger's expert mixing before the action is kept)."""
    actor = TensorDictModule(
        E2EActor(config, model),
        in_keys=[
            keys.OBS_RGB,
            keys.OBS_DEPTH,
            keys.OBS_HEADING,
            keys.INSTR_TOKENS,
            keys.E2E_STATE,
            keys.E2E_PREV_ACTION,
        ],
        out_keys=[keys.E2E_LOGITS, keys.ACTION, keys.E2E_STATE],
    )
    stages: list[TensorDictModule] = [actor]
    if mixing is not None:
        stages.append(
            TensorDictModule(
                mixing, in_keys=[keys.ACTION, keys.EXPERT_ACTION], out_keys=[keys.ACTION]
            )
        )
    stages.append(
        TensorDictModule(RememberAction(), in_keys=[keys.ACTION], out_keys=[keys.E2E_PREV_ACTION])
    )
    return TensorDictSequential(*stages)
