"""End-to-end agent hyper-parameters (VLN-CE's Seq2Seq and CMA): one validated dataclass and two
named presets.

Example:
    >>> cfg = E2EConfig.preset("cpu", variant="cma", vocab_size=500)
    >>> cfg.view_width, cfg.state_layers
    (24, 2)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from topovln.errors import require_at_least
from topovln.presets import preset_with_overrides

E2E_VARIANTS = ("seq2seq", "cma")
N_ACTIONS = 4  # STOP, FORWARD, TURN_LEFT, TURN_RIGHT


@dataclass(frozen=True)
class E2EConfig:
    """Everything that shapes an end-to-end agent; ``E2EConfig.preset("cpu" | "paper", ...)``."""

    variant: Literal["seq2seq", "cma"] = "seq2seq"
    """"seq2seq": instruction summary + visual features + previous action -> GRU -> action
    (VLN-CE's Seq2Seq). "cma": a state GRU, attention from the state over the instruction, from
    the attended instruction over the RGB and depth feature maps, and a second GRU
    (VLN-CE's cross-modal attention model)."""
    vocab_size: int = 0
    """The dataset's vocabulary size (token 0 is padding); set from the dataset."""
    pano_height: int = 144
    """Height of the observation panorama (the egocentric view keeps it)."""
    pano_width: int = 576
    """Width of the observation panorama; the egocentric view is its 90-degree front,
    ``pano_width // 4`` columns centred on the agent's heading."""
    depth_scale: float = 15.0
    """Depth is divided by this (m) before the depth encoder."""
    word_dim: int = 50
    """Word embedding width (VLN-CE: 50-d GloVe; learned here: none can be downloaded)."""
    instr_hidden: int = 128
    """LSTM width of the instruction encoder (CMA: per direction, bidirectional)."""
    rgb_channels: tuple[int, ...] = (32, 64, 128, 128)
    """Channels of the RGB encoder's stride-2 3x3 convolutions (trained from scratch)."""
    depth_channels: tuple[int, ...] = (32, 64, 128, 128)
    """Channels of the depth encoder's stride-2 3x3 convolutions (trained from scratch)."""
    rgb_dim: int = 256
    """RGB feature width (VLN-CE: 256)."""
    depth_dim: int = 128
    """Depth feature width (VLN-CE: 128)."""
    prev_action_dim: int = 32
    """Embedding width of the previous action (a fifth id for "none yet")."""
    hidden: int = 512
    """GRU state width (VLN-CE: 512)."""
    inflection_weight: float = 3.2
    """Loss weight of steps where the expert's action changes (VLN-CE's R2R value); 1 is plain
    cross-entropy."""

    def __post_init__(self) -> None:
        if self.variant not in E2E_VARIANTS:
            raise ValueError(f"E2EConfig.variant={self.variant!r}: expected one of {E2E_VARIANTS}")
        if self.vocab_size < 0:
            raise ValueError(f"E2EConfig.vocab_size={self.vocab_size}: must be >= 0")
        if self.pano_width % 8 or self.pano_width < 8:
            raise ValueError(
                f"E2EConfig.pano_width={self.pano_width}: must be a multiple of 8 (a 90-degree "
                "view centred on a column)"
            )
        require_at_least(
            self,
            1,
            "pano_height",
            "word_dim",
            "instr_hidden",
            "rgb_dim",
            "depth_dim",
            "prev_action_dim",
            "hidden",
        )
        for name in ("rgb_channels", "depth_channels"):
            channels = getattr(self, name)
            if not channels or min(channels) < 1:
                raise ValueError(f"E2EConfig.{name}={channels}: expected positive channel counts")
            if min(self.pano_height, self.view_width) < 2 ** len(channels):
                raise ValueError(
                    f"E2EConfig.{name}: {len(channels)} stride-2 convolutions need a view of at "
                    f"least {2 ** len(channels)} pixels, got {self.pano_height}x{self.view_width}"
                )
        if not self.depth_scale > 0 or self.inflection_weight < 1:
            raise ValueError(
                f"E2EConfig: depth_scale={self.depth_scale} must be > 0 and inflection_weight="
                f"{self.inflection_weight} >= 1"
            )

    @property
    def view_width(self) -> int:
        """Columns of the egocentric view (90 degrees of the panorama)."""
        return self.pano_width // 4

    @property
    def state_layers(self) -> int:
        """GRU states carried between steps: one (Seq2Seq) or two (CMA)."""
        return 2 if self.variant == "cma" else 1

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> E2EConfig:
        """The named preset ("cpu" or "paper") with field overrides."""
        return preset_with_overrides(cls, PRESETS, name, overrides)


PRESETS: dict[str, E2EConfig] = {
    # VLN-CE's widths; the paper's 144 x 576 panorama gives a 144 x 144 egocentric view.
    "paper": E2EConfig(),
    # The cpu controller's 32 x 96 panorama (so both agents share one env): a 32 x 24 view.
    "cpu": E2EConfig(
        pano_height=32,
        pano_width=96,
        word_dim=32,
        instr_hidden=64,
        rgb_channels=(16, 32, 32),
        depth_channels=(16, 32, 32),
        rgb_dim=64,
        depth_dim=32,
        prev_action_dim=16,
        hidden=128,
    ),
}
