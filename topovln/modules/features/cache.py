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
from topovln.world import House, MeshScene


def feature_cache_path(
    topo: TopoMap,
    map_file: str | os.PathLike[str],
    extractor: NodeFeatureExtractor,
    cache_dir: str | os.PathLike[str],
) -> Path:
    """Where the features of the map stored in `map_file` are cached for `extractor`."""
    return node_feature_path(topo, map_file, extractor.digest, cache_dir)


def map_features(
    topo: TopoMap,
    map_file: str | os.PathLike[str],
    extractor: NodeFeatureExtractor,
    cache_dir: str | os.PathLike[str],
    house: House | MeshScene | None = None,
) -> torch.Tensor:
    """The map's node features [N, dim], read from the cache or computed and cached; `house`
    (the map's) is read only by extractors that label nodes from the scene ("labels")."""
    path = feature_cache_path(topo, map_file, extractor, cache_dir)
    if path.is_file():
        feat = np.load(path, allow_pickle=False)
        if feat.shape == (topo.num_nodes, extractor.dim) and feat.dtype == np.float32:
            return torch.from_numpy(feat)
    feat = extractor.map_node_features(topo, house)
    with atomic_path(path) as tmp:
        np.save(tmp, feat.numpy())
    return feat
