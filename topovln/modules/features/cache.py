"""Per-map node features on disk, keyed by the map file's bytes and the extractor's digest, so a
rebuilt map or a different encoder never reads stale features.

Example:
    >>> feat = map_features(topo, "cache/maps/house-0000/ag.npz", extractor, "cache/node_feat")
    >>> feat.shape  # doctest: +SKIP
    torch.Size([39, 128])
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from topovln.io import atomic_path
from topovln.maps.store import node_feature_path
from topovln.maps.topomap import TopoMap
from topovln.modules.features.extractors import NodeFeatureExtractor
from topovln.modules.features.labels import panorama_tensor

EXTRACT_BATCH = 64


def feature_cache_path(
    topo: TopoMap,
    map_file: str | os.PathLike[str],
    extractor: NodeFeatureExtractor,
    cache_dir: str | os.PathLike[str],
) -> Path:
    """Where the features of the map stored in `map_file` are cached for `extractor`."""
    return node_feature_path(topo, map_file, extractor.digest, cache_dir)


def extract_node_features(topo: TopoMap, extractor: NodeFeatureExtractor) -> torch.Tensor:
    """float32 [N, extractor.dim] features of the map's node panoramas."""
    out = []
    for start in range(0, topo.num_nodes, EXTRACT_BATCH):
        rows = slice(start, start + EXTRACT_BATCH)
        out.append(
            extractor(panorama_tensor(topo.rgb[rows], topo.depth[rows], extractor.depth_scale))
        )
    return torch.cat(out) if out else torch.zeros(0, extractor.dim)


def map_features(
    topo: TopoMap,
    map_file: str | os.PathLike[str],
    extractor: NodeFeatureExtractor,
    cache_dir: str | os.PathLike[str],
) -> torch.Tensor:
    """The map's node features [N, dim], read from the cache or computed and cached."""
    path = feature_cache_path(topo, map_file, extractor, cache_dir)
    if path.is_file():
        feat = np.load(path, allow_pickle=False)
        if feat.shape == (topo.num_nodes, extractor.dim) and feat.dtype == np.float32:
            return torch.from_numpy(feat)
    feat = extract_node_features(topo, extractor)
    with atomic_path(path) as tmp:
        np.save(tmp, feat.numpy())
    return feat
