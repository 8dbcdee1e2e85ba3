"""Controller hyper-parameters: one validated dataclass and two named presets."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from topovln.modules.controller.low_level import LOW_LEVEL_CONTROLLERS, check_low_level
from topovln.presets import preset_with_overrides
from topovln.world.geometry import N_SECTORS


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def check_rotation_ensemble(field: str, value: Any, allow_none: bool = False) -> None:
    """Raise a ValueError naming ``field`` unless ``value`` is a rotation count of
    `RotationEnsemble` (an integer dividing N_SECTORS; 1 = off), or None where ``allow_none``
    (a recipe override that keeps the checkpoint's)."""
    if (allow_none and value is None) or (_is_int(value) and value >= 1 and not N_SECTORS % value):
        return
    null = " or null" if allow_none else ""
    raise ValueError(f"{field}={value!r}: must be an integer dividing {N_SECTORS} (1 = off){null}")


@dataclass(frozen=True)
class ControllerConfig:
    """Everything that shapes the hierarchical controller; `ControllerConfig.preset(name, **kw)`.

    "paper" follows appendix Tables 4-6 and the best AG bias of the controller table (sigma^2 = 3)
    at the sim's paper panorama size (144 x 576; the paper does not give its own); "cpu" is a
    narrow variant for 64 x 192 panoramas sized for two CPU cores.

    Example:
        >>> cfg = ControllerConfig.preset("cpu", sigma2=None)
        >>> cfg.embed_dim
        256
    """

    # Panorama rows H of every encoder input ([..., H, W, 4]); as sim.PanoramaConfig's preset.
    pano_height: int = 144
    # Panorama columns W (a multiple of 24, so every sector spans W // 24 columns).
    pano_width: int = 576
    # Metres mapped to 1.0 in the depth channel (input depth = metres / depth_scale, unclipped);
    # sim.PanoramaConfig.far (15 m), the depth of pixels where nothing was hit, maps to 1.
    depth_scale: float = 15.0
    # Output channels of the four circular conv stages (the input has 4: R, G, B, depth).
    conv_channels: tuple[int, ...] = (64, 128, 256, 512)
    # Kernel size of each stage's circular convolution.
    conv_kernels: tuple[int, ...] = (7, 5, 3, 3)
    # Stride of each stage's circular convolution.
    conv_strides: tuple[int, ...] = (3, 2, 1, 1)
    # Kernel size of each stage's circular max pool.
    pool_kernels: tuple[int, ...] = (3, 2, 2, 2)
    # Stride of each stage's circular max pool.
    pool_strides: tuple[int, ...] = (2, 2, 2, 2)
    # Width of the panorama embedding z (Flatten + FC output).
    embed_dim: int = 3584
    # Hidden widths of the direction classifier over
    # (z_prev, z_prev - z_curr, z_curr, z_curr - z_k, z_k).
    classifier_hidden: tuple[int, ...] = (512, 256, 128)
    # Hidden widths of the distance regressor over (z_curr, z_curr - z_k, z_k).
    regressor_hidden: tuple[int, ...] = (256, 128)
    # Variance (in sectors^2) of the stubbornness bias; None = unbiased.
    sigma2: float | None = 3.0
    # Localisation threshold d (metres): a subgoal with predicted rho <= d is consumed.
    localisation_threshold: float = 0.5
    # Subgoals consumed at most per env step (each one re-evaluates C_high in the same step).
    max_advances: int = 2
    # Registry name of the low-level controller C_low: "facing" (the paper's), "clearance"
    # (the same rule over the sectors the depth panorama shows free), "clearance_memory"
    # (clearance that also keeps off the sectors it bumped into lately) or
    # "clearance_memory_moved" (whose memory counts only the FORWARDs that moved); low_level.py.
    low_level: str = "facing"
    # Clearance C_low only: metres of straight path that must be free before a FORWARD (a 0.25 m
    # step plus a margin for the navigation grid's 5 cm cells).
    clearance: float = 0.3
    # Clearance C_low only: the agent's radius, metres (envs.NavEnvConfig.agent_radius).
    body_radius: float = 0.18
    # Clearance C_low only: camera height above the floor, metres (sim.PanoramaConfig's).
    camera_height: float = 1.25
    # Clearance C_low only: elevation span of the panorama rows, degrees (sim.PanoramaConfig's).
    vertical_fov_deg: float = 90.0
    # Clearance-memory C_lows only: FORWARD steps a sector stays blocked after a FORWARD in it
    # collided. What is lower than the camera hides below the panorama within camera_height /
    # tan(vfov / 2) = 1.25 m of the default rig: 5 steps of 0.25 m.
    bump_memory: int = 5
    # Weight of the direction cross-entropy in the loss (the paper uses 0.5).
    phi_loss_weight: float = 0.5
    # Weight of the distance MSE in the loss (the paper uses 0.5).
    rho_loss_weight: float = 0.5
    # Random whole-sector rotation of each training sample (panoramas and phi together).
    augment_rotation: bool = True
    # Also mirror half the training samples (panoramas of the mirror-image house, phi -> -phi;
    # an addition to the paper, off in both presets).
    augment_mirror: bool = False
    # Seed of the torch generators of the rotation augmentation and the DAgger mixing.
    seed: int = 0
    # Inference only: average C_high over this many evenly spaced whole-sector rotations of its
    # inputs (a divisor of 24; 1 = off, as in the paper). See modules/controller/ensemble.py.
    rotation_ensemble: int = 1
    # Inference only: also average over the mirrored inputs of each rotation (2 x the passes;
    # an addition to the paper). See modules/controller/ensemble.py.
    mirror_ensemble: bool = False

    def __post_init__(self) -> None:
        for name in (
            "pano_height",
            "pano_width",
            "embed_dim",
            "max_advances",
            "seed",
            "bump_memory",
        ):
            value = getattr(self, name)
            low = 0 if name in ("max_advances", "seed") else 1
            if not _is_int(value) or value < low:
                raise ValueError(f"ControllerConfig.{name}={value!r}: must be an integer >= {low}")
        check_rotation_ensemble("ControllerConfig.rotation_ensemble", self.rotation_ensemble)
        if self.pano_width % N_SECTORS:
            raise ValueError(
                f"ControllerConfig.pano_width={self.pano_width!r}: "
                f"must be a multiple of {N_SECTORS}"
            )
        stages = ("conv_channels", "conv_kernels", "conv_strides", "pool_kernels", "pool_strides")
        for name in stages + ("classifier_hidden", "regressor_hidden"):
            value = getattr(self, name)
            if not isinstance(value, tuple) or not all(_is_int(v) and v >= 1 for v in value):
                raise ValueError(
                    f"ControllerConfig.{name}={value!r}: must be a tuple of integers >= 1"
                )
        if not self.conv_channels:
            raise ValueError("ControllerConfig.conv_channels=(): needs at least one stage")
        for name in stages[1:]:
            if len(getattr(self, name)) != len(self.conv_channels):
                raise ValueError(
                    f"ControllerConfig.{name}={getattr(self, name)!r}: must have one entry per "
                    f"conv stage ({len(self.conv_channels)}, as conv_channels)"
                )
        for name in (
            "depth_scale",
            "localisation_threshold",
            "clearance",
            "body_radius",
            "camera_height",
            "vertical_fov_deg",
        ):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or value <= 0:
                raise ValueError(f"ControllerConfig.{name}={value!r}: must be a number > 0")
        if self.sigma2 is not None and (
            not isinstance(self.sigma2, (int, float))
            or isinstance(self.sigma2, bool)
            or self.sigma2 <= 0
        ):
            raise ValueError(f"ControllerConfig.sigma2={self.sigma2!r}: must be > 0 or None")
        for name in ("phi_loss_weight", "rho_loss_weight"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or value < 0:
                raise ValueError(f"ControllerConfig.{name}={value!r}: must be a number >= 0")
        check_low_level("ControllerConfig.low_level", self.low_level)
        LOW_LEVEL_CONTROLLERS[self.low_level].from_config(self)  # its own checks (geometry)
        for name in ("augment_rotation", "augment_mirror", "mirror_ensemble"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(
                    f"ControllerConfig.{name}={getattr(self, name)!r}: must be True or False"
                )

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> ControllerConfig:
        """The named preset ("cpu" or "paper") with field overrides."""
        return preset_with_overrides(cls, PRESETS, name, overrides)


PRESETS: dict[str, ControllerConfig] = {
    "paper": ControllerConfig(),
    "cpu": ControllerConfig(
        pano_height=64,
        pano_width=192,
        conv_channels=(16, 32, 64, 64),
        conv_strides=(2, 1, 1, 1),
        embed_dim=256,
        classifier_hidden=(256, 128, 64),
        regressor_hidden=(128, 64),
    ),
}
