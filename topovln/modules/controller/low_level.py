"""Low-level controllers C_low: a waypoint direction (biased phi) and the heading -> an action.

A recipe names the implementation (`ControllerConfig.low_level`); `build_low_level` turns the
config into a module. Every implementation reads ``phi_biased`` [..., 24] and ``heading``
[..., 1] (radians), then the tensordict keys its ``reads`` names (the clearance C_low: the
observation's depth panorama [..., H, W, 1], metres), and returns one int64 action per env,
shape [...] (VLN-CE ids, `sim.kinematics.Action`), then the keys its ``writes`` names (carried
state, declared in `keys.CONTROLLER_STATE`).

Example:
    >>> c_low = build_low_level(ControllerConfig.preset("cpu"))
    >>> c_low(phi_biased, heading)  # FORWARD where the agent faces argmax(phi_biased), else a turn
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import torch
from tensordict.utils import NestedKey
from torch import nn

from topovln.keys import COLLISION, CTRL_BUMPS, CTRL_WALKED, OBS_DEPTH
from topovln.modules.controller.sectors import sector_distance, sector_offset, yaw_to_sector
from topovln.sim.kinematics import Action
from topovln.world.geometry import N_SECTORS, SECTOR_RAD, column_yaw, row_elevation

if TYPE_CHECKING:
    from topovln.modules.controller.config import ControllerConfig


class LowLevelController(nn.Module):
    """Interface of C_low: ``forward(phi_biased [..., 24], heading [..., 1], *reads) -> action
    [...]`` (``(action, *writes)`` where it ``writes`` state)."""

    # Tensordict keys read after (phi_biased, heading) and written after the action.
    reads: ClassVar[tuple[NestedKey, ...]] = ()
    writes: ClassVar[tuple[NestedKey, ...]] = ()

    @classmethod
    def from_config(cls, config: ControllerConfig) -> LowLevelController:
        """The controller for ``config`` (its C_low fields); without any: ``cls()``."""
        return cls()

    def forward(self, phi_biased: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError(f"{type(self).__name__} must implement forward")


def face_and_walk(target: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
    """FORWARD where ``heading`` [..., 1] lies in sector ``target`` [...], else the shorter turn.

    TURN_LEFT (counter-clockwise, towards higher sector indices) when the target is 1..12 sectors
    counter-clockwise (a half-turn tie turns left), TURN_RIGHT otherwise.
    """
    offset = sector_offset(target, yaw_to_sector(heading.squeeze(-1)))
    turn = torch.where(offset <= N_SECTORS // 2, Action.TURN_LEFT, Action.TURN_RIGHT)
    return torch.where(offset == 0, Action.FORWARD, turn).long()


def _check_inputs(name: str, phi_biased: torch.Tensor, heading: torch.Tensor) -> None:
    if phi_biased.shape[-1] != N_SECTORS or heading.shape[-1:] != (1,):
        raise ValueError(
            f"{name}: expected phi_biased [..., {N_SECTORS}] and heading [..., 1], "
            f"got {tuple(phi_biased.shape)} and {tuple(heading.shape)}"
        )


class FacingController(LowLevelController):
    """The paper's C_low: FORWARD if the heading's sector is argmax(phi'), else the shorter turn."""

    def forward(self, phi_biased: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
        _check_inputs("FacingController", phi_biased, heading)
        return face_and_walk(phi_biased.argmax(-1), heading)


class ClearanceController(LowLevelController):
    """The paper's rule, steering round what its depth shows in the way: no walking into walls.

    The paper's C_low walks towards argmax(phi') whatever lies there, and leaves room for "more
    sophisticated robot-specific controllers" (appendix, C_low). This one keeps the rule where
    argmax(phi')'s straight path is free; where it is not, it heads for the free sector nearest
    to it (as the vector field histogram of Borenstein and Koren, 1991, picks the free direction
    nearest the target), the side with the larger phi' where two are as near; all blocked:
    argmax(phi') as before. Free is judged from the current depth panorama alone (no memory;
    `ClearanceMemoryController` adds one): every pixel at or below the horizon becomes a point
    of the floor plan, at horizontal range depth * cos(elevation) in its column's world
    direction; sector s is blocked when a point lies ahead of the agent along s's centre
    direction, within ``clearance + body_radius``, and nearer than ``body_radius`` to that line
    (the swept body of a ``clearance`` metre step).

    The floor never counts: below the horizon it is first seen at ``camera_height /
    tan(vfov / 2)`` (1.25 m for the sim's default rig), beyond any point that can block (checked
    here). Obstacles lower than the camera and nearer than that are below the field of view: it
    cannot see them (nor can C_high).

    Example:
        >>> c_low = ClearanceController(vertical_fov_deg=90.0, camera_height=1.25)
        >>> action = c_low(phi_biased, heading, depth)  # depth [..., H, W, 1], world-aligned
    """

    reads = (OBS_DEPTH,)

    def __init__(
        self,
        vertical_fov_deg: float = 90.0,
        camera_height: float = 1.25,
        body_radius: float = 0.18,
        clearance: float = 0.3,
    ):
        super().__init__()
        reach = clearance + body_radius
        nearest_floor = camera_height / math.tan(math.radians(vertical_fov_deg) / 2)
        if not 0 < reach < nearest_floor:
            raise ValueError(
                f"ClearanceController: clearance + body_radius = {reach:.3f} m must be in "
                f"(0, {nearest_floor:.3f}) m, where a {vertical_fov_deg:g} degree panorama from "
                f"{camera_height:g} m first sees the floor"
            )
        self.vertical_fov = math.radians(vertical_fov_deg)
        self.body_radius = body_radius
        self.reach = reach
        yaw = torch.arange(N_SECTORS) * SECTOR_RAD
        # Each sector's centre direction and its left normal, [2, 24]: a point's coordinates
        # along and across the step are its products with them.
        self.register_buffer("along_axes", torch.stack([yaw.cos(), yaw.sin()]), persistent=False)
        self.register_buffer("across_axes", torch.stack([-yaw.sin(), yaw.cos()]), persistent=False)
        self._rays: dict[tuple[int, int, torch.device], tuple[int, torch.Tensor]] = {}

    @classmethod
    def from_config(cls, config: ControllerConfig) -> ClearanceController:
        return cls(**cls.geometry(config))

    @staticmethod
    def geometry(config: ControllerConfig) -> dict[str, float]:
        """The constructor's rig and step arguments from ``config``."""
        names = ("vertical_fov_deg", "camera_height", "body_radius", "clearance")
        return {name: getattr(config, name) for name in names}

    def blocked(self, depth: torch.Tensor) -> torch.Tensor:
        """Sectors whose straight path is not free: bool [..., 24] from depth [..., H, W, 1]."""
        if depth.ndim < 3 or depth.shape[-1] != 1:
            raise ValueError(
                f"ClearanceController: expected depth [..., H, W, 1], got {tuple(depth.shape)}"
            )
        first, rays = self._floor_rays(*depth.shape[-3:-1], depth.device)
        # Horizontal range of each pixel from the horizon down, times its column's direction.
        points = (depth[..., first:, :, :].float() * rays).flatten(-3, -2)  # [..., P, 2]
        along, across = points @ self.along_axes, points @ self.across_axes  # [..., P, 24]
        hit = (along > 0) & (along < self.reach) & (across.abs() < self.body_radius)
        return hit.any(-2)

    def _floor_rays(self, h: int, w: int, device: torch.device) -> tuple[int, torch.Tensor]:
        """For an h x w panorama: the first row at or below the horizon (rows above it add only
        the ceiling: walls show lower down as well) and, from it on, cos(elevation) times each
        column's world direction, [h', w, 2]; computed once per size."""
        key = (h, w, device)
        if key not in self._rays:
            elevation = row_elevation(h, self.vertical_fov)
            first = int(np.flatnonzero(elevation <= 0)[0])
            yaw = column_yaw(w)
            rays = np.cos(elevation[first:])[:, None, None] * np.stack(
                [np.cos(yaw), np.sin(yaw)], -1
            )
            self._rays[key] = first, torch.from_numpy(rays).float().to(device)
        return self._rays[key]

    def forward(
        self, phi_biased: torch.Tensor, heading: torch.Tensor, depth: torch.Tensor
    ) -> torch.Tensor:
        _check_inputs(type(self).__name__, phi_biased, heading)
        return self.steer(phi_biased, heading, self._blocked_like(depth, phi_biased))

    def _blocked_like(self, depth: torch.Tensor, phi_biased: torch.Tensor) -> torch.Tensor:
        blocked = self.blocked(depth)
        if blocked.shape != phi_biased.shape:
            raise ValueError(
                f"{type(self).__name__}: depth {tuple(depth.shape)} does not match phi_biased "
                f"{tuple(phi_biased.shape)} (one panorama per env)"
            )
        return blocked

    @staticmethod
    def steer(
        phi_biased: torch.Tensor, heading: torch.Tensor, blocked: torch.Tensor
    ) -> torch.Tensor:
        """The action towards argmax(phi_biased), or the nearest sector not ``blocked``."""
        wanted = phi_biased.argmax(-1, keepdim=True)
        sectors = torch.arange(N_SECTORS, device=phi_biased.device)
        # Nearest first; phi' (a distribution, in [0, 1]) only orders sectors equally near.
        score = phi_biased - sector_distance(sectors, wanted).to(phi_biased.dtype)
        free_target = score.masked_fill(blocked, -math.inf).argmax(-1)
        target = torch.where(blocked.all(-1), wanted.squeeze(-1), free_target)
        return face_and_walk(target, heading)


class ClearanceMemoryController(ClearanceController):
    """The clearance C_low that also keeps off where it bumped: what the depth cannot show.

    Furniture lower than the camera (beds, coffee tables) leaves the panorama's view within
    1.25 m, so the clearance rule walks into it again and again while C_high points past it
    (Table 2's stuck episodes: 139-261 collisions in 300 steps). Here a FORWARD that collided
    (the observation's ``collision``) blocks the heading's sector for the next ``memory``
    FORWARD steps (``("ctrl", "bumps")``, a countdown per sector carried by the env, counted
    down a step later, when ``("ctrl", "walked")`` says the last action was FORWARD), on top of
    what the depth shows; the clearance rule then walks round. Turning does not count down: the
    obstacle is still there until the agent has moved.

    Every FORWARD counts down here, one that collided as well: against an obstacle wider than
    ``memory`` sectors the agent bumps into one sector after another while the first ones free
    up again, and stays pressed there (Table 2's point goals: 64-87 collisions in 300 steps).
    `ClearanceMovedMemoryController` counts only the FORWARDs that moved.

    Example:
        >>> c_low = ClearanceMemoryController(memory=5)
        >>> action, bumps, walked = c_low(phi_biased, heading, depth, collision, bumps, walked)
    """

    reads = (OBS_DEPTH, COLLISION, CTRL_BUMPS, CTRL_WALKED)
    writes = (CTRL_BUMPS, CTRL_WALKED)
    # Whether a FORWARD that collided counts the memory down.
    collided_counts: ClassVar[bool] = True

    def __init__(self, memory: int = 5, **geometry: float):
        """``geometry``: `ClearanceController`'s arguments."""
        super().__init__(**geometry)
        if not memory >= 1:
            raise ValueError(f"{type(self).__name__}: memory={memory!r} must be >= 1")
        self.memory = memory

    @classmethod
    def from_config(cls, config: ControllerConfig) -> ClearanceMemoryController:
        return cls(config.bump_memory, **cls.geometry(config))

    def forward(
        self,
        phi_biased: torch.Tensor,
        heading: torch.Tensor,
        depth: torch.Tensor,
        collision: torch.Tensor,
        bumps: torch.Tensor,
        walked: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        _check_inputs(type(self).__name__, phi_biased, heading)
        if (
            bumps.shape != phi_biased.shape
            or collision.shape != heading.shape
            or walked.shape != heading.shape
        ):
            raise ValueError(
                f"{type(self).__name__}: expected bumps {tuple(phi_biased.shape)}, collision "
                f"and walked {tuple(heading.shape)}, got {tuple(bumps.shape)}, "
                f"{tuple(collision.shape)} and {tuple(walked.shape)}"
            )
        collision = collision.bool().to(bumps.device)
        counted = walked.bool() if self.collided_counts else walked.bool() & ~collision
        bumps = torch.where(counted, (bumps - 1).clamp(min=0), bumps)
        sectors = torch.arange(N_SECTORS, device=bumps.device)
        facing = sectors == yaw_to_sector(heading).to(bumps.device)  # [..., 24]
        bumps = torch.where(collision & facing, self.memory, bumps)
        blocked = self._blocked_like(depth, phi_biased)
        if not self.collided_counts:
            # Nowhere left to go: forget the bumps rather than press on where none counts down.
            bumps = torch.where((blocked | (bumps > 0)).all(-1, keepdim=True), 0, bumps)
        action = self.steer(phi_biased, heading, blocked | (bumps > 0))
        return action, bumps, (action == Action.FORWARD).unsqueeze(-1).long()


class ClearanceMovedMemoryController(ClearanceMemoryController):
    """`ClearanceMemoryController` whose memory counts down only the FORWARDs that moved.

    A FORWARD that collided (sliding along the obstacle included) leaves every countdown as it
    was, so the sectors it bumped into stay blocked until the agent has walked ``memory`` steps
    clear of them: pressed against something wider than ``memory`` sectors it turns further
    round it, not back into it. Where the depth and the bumps leave no sector free it forgets
    the bumps (the depth alone then steers), as nothing would count them down.

    Measured on 300 unseen Table 2 tasks (README, "A memory that counts only the steps that
    moved"): about half `ClearanceMemoryController`'s collisions and no failure left pressed
    against an obstacle, at the same success: those failures were C_high's wrong directions.

    Example:
        >>> c_low = ClearanceMovedMemoryController(memory=5)
        >>> action, bumps, walked = c_low(phi_biased, heading, depth, collision, bumps, walked)
    """

    collided_counts = False


LOW_LEVEL_CONTROLLERS: dict[str, type[LowLevelController]] = {
    "facing": FacingController,
    "clearance": ClearanceController,
    "clearance_memory": ClearanceMemoryController,
    "clearance_memory_moved": ClearanceMovedMemoryController,
}


def check_low_level(field: str, name: str | None, allow_none: bool = False) -> None:
    """Raise a ValueError naming ``field`` unless ``name`` is a registered C_low (or None, where
    ``allow_none``: a recipe override that keeps the checkpoint's)."""
    if name in LOW_LEVEL_CONTROLLERS or (allow_none and name is None):
        return
    null = " or null" if allow_none else ""
    raise ValueError(f"{field}={name!r}: expected one of {sorted(LOW_LEVEL_CONTROLLERS)}{null}")


def build_low_level(config: ControllerConfig) -> LowLevelController:
    """The registered C_low ``config.low_level`` (keys of `LOW_LEVEL_CONTROLLERS`; the config
    has checked the name)."""
    return LOW_LEVEL_CONTROLLERS[config.low_level].from_config(config)
