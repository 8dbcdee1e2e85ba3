"""Node feature extractors: panoramas [..., H, W, 4] (RGB / 255, depth / depth_scale) in,
features [..., dim] out, each with a `digest` naming exactly what computes them (cache key).
`map_node_features(topo, house)` gives a whole map's; the "labels" diagnostic reads the house.

Example:
    >>> extractor = build_extractor(FeatureConfig.preset("cpu", backbone="pixels"))
    >>> extractor(torch.rand(3, 64, 192, 4)).shape
    torch.Size([3, 192])
"""

from __future__ import annotations

import hashlib
import importlib
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from topovln.io import file_digest
from topovln.maps.topomap import TopoMap
from topovln.modules.features.config import FeatureConfig
from topovln.modules.features.labels import (
    OBJECT_NAMES,
    panorama_tensor,
    render_views,
)
from topovln.modules.features.pretrain import load_encoder
from topovln.sim import PanoramaConfig
from topovln.world import House, MeshScene
from topovln.world.house import ROOM_TYPES

EXTRACT_BATCH = 64
# Width of a label vector: room-type one-hot (none outside every room), then visible objects.
LABELS_DIM = len(ROOM_TYPES) + len(OBJECT_NAMES)

# ImageNet statistics of torchvision's classification weights.
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class NodeFeatureExtractor(nn.Module):
    """Base of the extractors: frozen, `dim` features per panorama, `digest` for caches."""

    dim: int
    digest: str
    depth_scale: float
    # Whether map_node_features needs the map's house (callers load it only then).
    reads_house: bool = False

    def __init__(self, depth_scale: float) -> None:
        super().__init__()
        self.depth_scale = depth_scale

    def features(self, pano: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    @torch.no_grad()
    def forward(self, pano: torch.Tensor) -> torch.Tensor:
        if pano.dim() < 3 or pano.shape[-1] != 4:
            raise ValueError(
                f"{type(self).__name__}: expected panoramas [..., H, W, 4], got {tuple(pano.shape)}"
            )
        lead = pano.shape[:-3]
        out = self.features(pano.reshape(-1, *pano.shape[-3:]).float())
        return out.reshape(*lead, self.dim)

    def map_node_features(
        self, topo: TopoMap, house: House | MeshScene | None = None
    ) -> torch.Tensor:
        """float32 [N, dim] features of the map's node panoramas (`house` unused here)."""
        out = []
        for start in range(0, topo.num_nodes, EXTRACT_BATCH):
            rows = slice(start, start + EXTRACT_BATCH)
            out.append(self(panorama_tensor(topo.rgb[rows], topo.depth[rows], self.depth_scale)))
        return torch.cat(out) if out else torch.zeros(0, self.dim)


class PretrainedExtractor(NodeFeatureExtractor):
    """The encoder pretrained on room and object labels (topovln.modules.features.pretrain):
    its embedding, or (``encoder_output="labels"``) its predicted label probabilities."""

    def __init__(self, config: FeatureConfig) -> None:
        super().__init__(config.depth_scale)
        self.net, meta = load_encoder(config.encoder_path, config)
        self.labels = config.encoder_output == "labels"
        self.dim = LABELS_DIM if self.labels else config.feat_dim
        self.digest = f"pretrained-{meta['digest']}" + ("-labels" if self.labels else "")
        self.metrics = meta["metrics"]

    def features(self, pano: torch.Tensor) -> torch.Tensor:
        if not self.labels:
            return self.net.embed(pano)
        _, room_logits, object_logits = self.net(pano)
        return torch.cat([room_logits.softmax(-1), object_logits.sigmoid()], -1)


class LabelsExtractor(NodeFeatureExtractor):
    """Diagnostic: the simulator's labels of each map node, [room-type one-hot (zeros outside
    every room), visible objects], rendered at the node with the map panoramas' size: what a
    perfect recogniser would give, identical in seen and unseen houses."""

    reads_house = True

    def __init__(self, config: FeatureConfig) -> None:
        super().__init__(config.depth_scale)
        self.dim = LABELS_DIM
        self.min_fraction = config.min_object_fraction
        text = f"labels-v1-objects{config.min_object_fraction:g}"
        self.digest = f"{text}-{hashlib.sha256(text.encode()).hexdigest()[:8]}"

    def features(self, pano: torch.Tensor) -> torch.Tensor:
        raise ValueError(
            "FeatureConfig.backbone='labels' reads the simulator's labels of a map's nodes, not "
            "panoramas: use map_features(..., house=...) (planner training and evaluation do)"
        )

    def map_node_features(
        self, topo: TopoMap, house: House | MeshScene | None = None
    ) -> torch.Tensor:
        if not isinstance(house, House):
            raise ValueError(
                f"FeatureConfig.backbone='labels': map of {topo.scene_id!r} needs its procedural "
                f"house (rooms and furniture) to label its nodes, got {type(house).__name__}"
            )
        if not topo.num_nodes:
            return torch.zeros(0, self.dim)
        pano = PanoramaConfig(height=topo.rgb.shape[1], width=topo.rgb.shape[2])
        views = render_views(house, topo.positions, pano, self.min_fraction)
        room = torch.from_numpy(views.room)
        rooms = F.one_hot(room.clamp(min=0), len(ROOM_TYPES)).float() * (room >= 0)[:, None]
        return torch.cat([rooms, torch.from_numpy(views.objects).float()], -1)


class PixelsExtractor(NodeFeatureExtractor):
    """Baseline: the RGB-D panorama area-averaged to `pixels_size`, flattened."""

    def __init__(self, config: FeatureConfig) -> None:
        super().__init__(config.depth_scale)
        self.size = config.pixels_size
        self.dim = 4 * self.size[0] * self.size[1]
        text = f"pixels-{self.size[0]}x{self.size[1]}-depth{config.depth_scale:g}"
        self.digest = f"{text}-{hashlib.sha256(text.encode()).hexdigest()[:8]}"

    def features(self, pano: torch.Tensor) -> torch.Tensor:
        return F.adaptive_avg_pool2d(pano.permute(0, 3, 1, 2), self.size).flatten(1)


class TorchvisionExtractor(NodeFeatureExtractor):
    """An ImageNet ResNet from a local weights file, on the RGB channels (pooled trunk output).

    torchvision is imported only here; without it this raises ImportError naming the package.
    """

    def __init__(self, config: FeatureConfig) -> None:
        super().__init__(config.depth_scale)
        try:
            models = importlib.import_module("torchvision.models")
        except ImportError:
            raise ImportError(
                "FeatureConfig.backbone='torchvision' needs the torchvision package, which is "
                f"not installed: pip install torchvision (the release built for torch "
                f"{torch.__version__.split('+')[0]}); or choose backbone 'pretrained' or "
                "'pixels'"
            ) from None
        if config.torchvision_weights is None:
            raise ValueError(
                "FeatureConfig.torchvision_weights=None: backbone 'torchvision' "
                f"needs a local weights file for {config.torchvision_arch}"
            )
        weights = Path(config.torchvision_weights)
        if not weights.is_file():
            raise FileNotFoundError(
                f"FeatureConfig.torchvision_weights={str(weights)!r}: no "
                "such file (a state dict of torchvision's "
                f"{config.torchvision_arch})"
            )
        net = getattr(models, config.torchvision_arch)(weights=None)
        net.load_state_dict(torch.load(weights, map_location="cpu", weights_only=True))
        self.dim = net.fc.in_features
        net.fc = nn.Identity()
        self.net = net.eval().requires_grad_(False)
        self.digest = f"{config.torchvision_arch}-{file_digest(weights)}"
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1))

    def features(self, pano: torch.Tensor) -> torch.Tensor:
        rgb = pano[..., :3].permute(0, 3, 1, 2)
        return self.net((rgb - self.mean) / self.std)


_EXTRACTORS = {
    "pretrained": PretrainedExtractor,
    "pixels": PixelsExtractor,
    "torchvision": TorchvisionExtractor,
    "labels": LabelsExtractor,
}


def build_extractor(config: FeatureConfig) -> NodeFeatureExtractor:
    """The extractor `config.backbone` names, frozen and in eval mode."""
    return _EXTRACTORS[config.backbone](config).eval()
