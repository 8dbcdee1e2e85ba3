"""TensorDictModule: ("map", "node_pano") in, ("map", "node_feat") out."""

from __future__ import annotations

from tensordict.nn import TensorDictModule

from topovln import keys
from topovln.modules.features.extractors import NodeFeatureExtractor


class NodeFeatureModule(TensorDictModule):
    """Fills MAP_NODE_FEAT float32 [..., N, dim] from MAP_NODE_PANO float [..., N, H, W, 4]
    (RGB / 255 and depth / extractor.depth_scale, as TopoMap.node_pano(depth_scale) gives).

    Example:
        >>> extractor = build_extractor(FeatureConfig.preset("cpu"))  # doctest: +SKIP
        >>> module = NodeFeatureModule(extractor)  # doctest: +SKIP
        >>> td = module(td)  # td["map", "node_feat"]  # doctest: +SKIP
    """

    def __init__(self, extractor: NodeFeatureExtractor) -> None:
        super().__init__(extractor, in_keys=[keys.MAP_NODE_PANO], out_keys=[keys.MAP_NODE_FEAT])
        self.dim = extractor.dim
