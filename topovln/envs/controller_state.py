"""The controller state a task env carries for its policy (`keys.CONTROLLER_STATE`).

The policy writes ``("ctrl", ...)`` at each step; the env declares it in its observation and
state specs, starts it at its reset values and copies each step's input into the next
observation, so the controller finds its state there (TorchRL's ``TensorDictPrimer`` does the
same for an env that does not).

Example:
    >>> state = reset_controller_state()            # {"phi_prev": [-1], "bumps": [0] * 24}
    >>> carry_controller_state(step_input, state)   # the policy's new values, where it wrote them
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded

from topovln import keys

# Every carried entry lives under "ctrl", so the env's dicts are keyed by the entry's name.
assert all(key[0] == "ctrl" for key in keys.CONTROLLER_STATE)


def controller_state_spec() -> Composite:
    """The ``"ctrl"`` entry of a task env's observation and state specs."""
    return Composite(
        {
            key[1]: Unbounded(shape=shape, dtype=torch.int64)
            for key, (shape, _) in keys.CONTROLLER_STATE.items()
        }
    )


def reset_controller_state() -> dict[str, torch.Tensor]:
    """The state at reset, by entry name."""
    return {
        key[1]: torch.full(shape, fill, dtype=torch.int64)
        for key, (shape, fill) in keys.CONTROLLER_STATE.items()
    }


def carry_controller_state(tensordict: TensorDictBase, state: dict[str, torch.Tensor]) -> None:
    """Copy into ``state`` every entry the step's input ``tensordict`` holds."""
    for key, (shape, _) in keys.CONTROLLER_STATE.items():
        value = tensordict.get(key, None)
        if value is not None:
            state[key[1]] = value.reshape(shape).to(torch.int64).clone()
