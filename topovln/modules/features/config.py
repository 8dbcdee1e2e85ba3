"""Node feature settings: which backbone fills ("map", "node_feat") and how it is pretrained."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from topovln.presets import preset_with_overrides

BACKBONES = ("pretrained", "torchvision", "pixels", "labels")
ENCODER_OUTPUTS = ("embedding", "labels")
TORCHVISION_ARCHS = ("resnet18", "resnet34", "resnet50", "resnet101", "resnet152")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class FeatureConfig:
    """How map node panoramas become node features; `FeatureConfig.preset("cpu" | "paper")`.

    "pretrained" (default) is a small circular CNN trained inside topovln on labels the simulator
    gives for free (room type, visible object categories), then frozen; "torchvision" runs an
    ImageNet backbone from a local weights file; "pixels" is the downsampled RGB-D panorama,
    flattened (a baseline); "labels" is a diagnostic, not a learned feature: the simulator's own
    labels of each map node (room type one-hot, visible object categories), i.e. perfect
    recognition, the same in every house (it renders the node's semantics, so it needs the
    node's house: ``map_features(..., house=...)``).

    Example:
        >>> cfg = FeatureConfig.preset("cpu", backbone="pixels")
        >>> cfg.pixels_size
        (4, 12)
    """

    # Which extractor fills ("map", "node_feat"): "pretrained", "torchvision", "pixels" or
    # "labels" (the simulator's room and object labels of each node: a diagnostic upper bound).
    backbone: str = "pretrained"
    # Pretrained encoder: what it hands the planner: "embedding" (its feat_dim-wide layer) or
    # "labels" (its predicted room-type and object probabilities, the layout of backbone
    # "labels", so the two differ only by the encoder's recognition errors).
    encoder_output: str = "embedding"
    # Width of the pretrained encoder's embedding, the node feature ("paper": 1024, the GNN input).
    feat_dim: int = 1024
    # Metres mapped to 1.0 in the depth channel of the encoder input (sim far clip: 15 m).
    depth_scale: float = 15.0
    # Pretrained encoder: output channels of its circular conv stages (input: R, G, B, depth).
    conv_channels: tuple[int, ...] = (64, 128, 256, 512)
    # Pretrained encoder: kernel of each stage's circular convolution.
    conv_kernels: tuple[int, ...] = (7, 5, 3, 3)
    # Pretrained encoder: stride of each stage's convolution (a 2x2 max pool follows every stage).
    conv_strides: tuple[int, ...] = (2, 1, 1, 1)
    # Pretrained encoder: the checkpoint file (written by pretraining, read by extraction).
    encoder_path: str = "models/features/pretrained-paper.pt"
    # Folder of cached per-map features, keyed by the map file and the extractor digest.
    cache_dir: str = "cache/node_feat"
    # Pretraining: passes over the training views.
    epochs: int = 25
    # Pretraining: views per optimiser step.
    batch_size: int = 32
    # Pretraining: AdamW learning rate (cosine decay to zero).
    lr: float = 2e-3
    # Pretraining: AdamW weight decay.
    weight_decay: float = 1e-4
    # Pretraining: random navigable points rendered per training house, besides the map nodes.
    extra_views_per_house: int = 150
    # Pretraining: whether the dataset's train houses (their map nodes and random points) are
    # among the views. False: only `encoder_houses` are, so the planners' training houses are as
    # new to the encoder as unseen ones and their node features carry the same errors.
    dataset_houses: bool = True
    # Pretraining: further procedural houses outside the dataset (seeds after every split's),
    # each rendered at `extra_views_per_house` random navigable points.
    encoder_houses: int = 0
    # Pretraining: an object category counts as visible when it covers at least this share of
    # the panorama's pixels.
    min_object_fraction: float = 0.002
    # Pretraining: loss = CE(room) + object_loss_weight * BCE(objects).
    object_loss_weight: float = 1.0
    # torchvision backbone: architecture name (its 1000-class head is dropped).
    torchvision_arch: str = "resnet152"
    # torchvision backbone: local weights file (a state dict saved from torchvision's model).
    torchvision_weights: str | None = None
    # pixels baseline: (rows, columns) the RGB-D panorama is area-averaged to before flattening.
    pixels_size: tuple[int, int] = (8, 24)

    def __post_init__(self) -> None:
        def bad(name: str, allowed: str) -> ValueError:
            return ValueError(f"FeatureConfig.{name}={getattr(self, name)!r}: expected {allowed}")

        if self.backbone not in BACKBONES:
            raise bad("backbone", f"one of {BACKBONES}")
        if self.encoder_output not in ENCODER_OUTPUTS:
            raise bad("encoder_output", f"one of {ENCODER_OUTPUTS}")
        for name in ("feat_dim", "epochs", "batch_size"):
            if not _is_int(getattr(self, name)) or getattr(self, name) < 1:
                raise bad(name, "an integer >= 1")
        for name in ("extra_views_per_house", "encoder_houses"):
            if not _is_int(getattr(self, name)) or getattr(self, name) < 0:
                raise bad(name, "an integer >= 0")
        if not isinstance(self.dataset_houses, bool):
            raise bad("dataset_houses", "true or false")
        if not self.dataset_houses and not (self.encoder_houses and self.extra_views_per_house):
            raise ValueError(
                "FeatureConfig.dataset_houses=False: the encoder then pretrains on "
                "encoder_houses alone; set encoder_houses and extra_views_per_house >= 1"
            )
        stages = ("conv_channels", "conv_kernels", "conv_strides")
        for name in stages:
            value = getattr(self, name)
            if (
                not isinstance(value, tuple)
                or not value
                or not all(_is_int(v) and v >= 1 for v in value)
            ):
                raise bad(name, "a non-empty tuple of integers >= 1")
            if len(value) != len(self.conv_channels):
                raise bad(name, f"one entry per stage ({len(self.conv_channels)})")
        for name in ("depth_scale", "lr", "object_loss_weight"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise bad(name, "a number > 0")
        if isinstance(self.weight_decay, bool) or not self.weight_decay >= 0:
            raise bad("weight_decay", "a number >= 0")
        if not 0 < self.min_object_fraction < 1:
            raise bad("min_object_fraction", "a fraction in (0, 1)")
        if self.torchvision_arch not in TORCHVISION_ARCHS:
            raise bad("torchvision_arch", f"one of {TORCHVISION_ARCHS}")
        size = self.pixels_size
        if not (
            isinstance(size, tuple) and len(size) == 2 and all(_is_int(s) and s >= 1 for s in size)
        ):
            raise bad("pixels_size", "(rows, columns), two integers >= 1")
        if not self.encoder_path or not self.cache_dir:
            raise ValueError("FeatureConfig.encoder_path and cache_dir must be non-empty paths")

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> FeatureConfig:
        """ "cpu": 128-d features from a narrow encoder, pretrained for the R2R-scale benchmark
        (its 61 train houses: map nodes + 50 random views each, 5 epochs; two CPU cores);
        "paper": 1024-d features (the GNN's input width in appendix B.1.1)."""
        return preset_with_overrides(cls, PRESETS, name, overrides)


PRESETS: dict[str, FeatureConfig] = {
    "paper": FeatureConfig(),
    "cpu": FeatureConfig(
        feat_dim=128,
        epochs=5,
        conv_channels=(16, 32, 64, 128),
        encoder_path="models/features/pretrained-r2r.pt",
        extra_views_per_house=50,
        pixels_size=(4, 12),
    ),
}
