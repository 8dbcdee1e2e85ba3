"""Node features behind ("map", "node_feat"): a circular CNN pretrained on free simulator labels
(room type, visible objects) and frozen (default), a torchvision backbone, or raw pixels.

>>> cfg = FeatureConfig.preset("cpu")
>>> extractor = build_extractor(cfg)                          # doctest: +SKIP
>>> feat = map_features(topo, map_file, extractor, cfg.cache_dir)  # doctest: +SKIP
"""

from topovln.modules.features.cache import map_features
from topovln.modules.features.config import BACKBONES, FeatureConfig
from topovln.modules.features.extractors import (
    LabelsExtractor,
    NodeFeatureExtractor,
    PixelsExtractor,
    PretrainedExtractor,
    TorchvisionExtractor,
    build_extractor,
)
from topovln.modules.features.labels import OBJECT_NAMES, Views, house_views, render_views
from topovln.modules.features.module import NodeFeatureModule
from topovln.modules.features.network import PanoramaFeatureNet
from topovln.modules.features.pretrain import (
    PretrainResult,
    check_pretrained_for,
    label_metrics,
    load_encoder,
    pretrain_encoder,
    save_encoder,
)

__all__ = [
    "BACKBONES",
    "OBJECT_NAMES",
    "FeatureConfig",
    "LabelsExtractor",
    "NodeFeatureExtractor",
    "NodeFeatureModule",
    "PanoramaFeatureNet",
    "PixelsExtractor",
    "PretrainResult",
    "PretrainedExtractor",
    "TorchvisionExtractor",
    "Views",
    "build_extractor",
    "label_metrics",
    "check_pretrained_for",
    "load_encoder",
    "map_features",
    "pretrain_encoder",
    "house_views",
    "render_views",
    "save_encoder",
]
