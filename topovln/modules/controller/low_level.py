"""Low-level controllers C_low: a waypoint direction (biased phi) and the heading -> an action.

A recipe names the implementation (`ControllerConfig.low_level`); `build_low_level` turns the name
into a module. Every implementation reads ``phi_biased`` [..., 24] and ``heading`` [..., 1]
(radians) and returns one int64 action per env, shape [...] (VLN-CE ids, `sim.kinematics.Action`).

Example:
    >>> c_low = build_low_level("facing")
    >>> c_low(phi_biased, heading)  # FORWARD where the agent faces argmax(phi_biased), else a turn
"""

from __future__ import annotations

import torch
from torch import nn

from topovln.modules.controller.sectors import sector_offset, yaw_to_sector
from topovln.sim.kinematics import Action
from topovln.world.geometry import N_SECTORS


class LowLevelController(nn.Module):
    """Interface of C_low: ``forward(phi_biased [..., 24], heading [..., 1]) -> action [...]``."""

    def forward(self, phi_biased: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError(f"{type(self).__name__} must implement forward")


class FacingController(LowLevelController):
    """The paper's C_low: FORWARD if the heading's sector is argmax(phi'), else the shorter turn.

    TURN_LEFT (counter-clockwise, towards higher sector indices) when the target is 1..12 sectors
    counter-clockwise (a half-turn tie turns left), TURN_RIGHT otherwise.
    """

    def forward(self, phi_biased: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
        if phi_biased.shape[-1] != N_SECTORS or heading.shape[-1:] != (1,):
            raise ValueError(
                f"FacingController: expected phi_biased [..., {N_SECTORS}] and heading [..., 1], "
                f"got {tuple(phi_biased.shape)} and {tuple(heading.shape)}"
            )
        offset = sector_offset(phi_biased.argmax(-1), yaw_to_sector(heading.squeeze(-1)))
        turn = torch.where(offset <= N_SECTORS // 2, Action.TURN_LEFT, Action.TURN_RIGHT)
        return torch.where(offset == 0, Action.FORWARD, turn).long()


LOW_LEVEL_CONTROLLERS: dict[str, type[LowLevelController]] = {"facing": FacingController}


def build_low_level(name: str) -> LowLevelController:
    """The registered C_low called ``name`` (keys of `LOW_LEVEL_CONTROLLERS`)."""
    if name not in LOW_LEVEL_CONTROLLERS:
        raise ValueError(
            f"build_low_level: unknown low-level controller {name!r}; "
            f"expected one of {sorted(LOW_LEVEL_CONTROLLERS)}"
        )
    return LOW_LEVEL_CONTROLLERS[name]()
