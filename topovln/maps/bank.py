"""Node panoramas of many maps in one tensor, looked up by (map id, node id).

An env that serves whole maps to a policy would otherwise copy every node panorama of its map
at every step (float32 [Nmax, H, W, 4]: 4.8 MB for 97 nodes at 32x96), although a controller
reads only the few nodes of its plan. With a bank, the env publishes the map's id
(``("map", "id")``, the house seed) and the policy gathers the plan's panoramas here, from one
copy of each map; training data can likewise store node ids instead of images.

Example:
    >>> bank = NodePanoramaBank({seed: topo}, depth_scale=15.0, size=(32, 96))  # doctest: +SKIP
    >>> bank.gather(torch.tensor([seed]), torch.tensor([[3, 5, -1]])).shape    # doctest: +SKIP
    torch.Size([1, 3, 32, 96, 4])
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch

from topovln.maps.topomap import TopoMap


class NodePanoramaBank:
    """``maps`` by map id (an int, e.g. the house seed): their node panoramas as
    ``TopoMap.node_pano(depth_scale, size)``, stacked once."""

    def __init__(
        self, maps: Mapping[int, TopoMap], depth_scale: float, size: tuple[int, int] | None = None
    ):
        if not maps:
            raise ValueError("NodePanoramaBank: no maps")
        self.ids = sorted(int(i) for i in maps)
        panos = [maps[i].node_pano(depth_scale, size) for i in self.ids]
        counts = [len(p) for p in panos]
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).tolist()
        self.offsets = dict(zip(self.ids, starts, strict=True))
        self.counts = dict(zip(self.ids, counts, strict=True))
        # One zero row at the end: what a padded (-1) node reads.
        self.pano = torch.from_numpy(np.concatenate([*panos, np.zeros_like(panos[0][:1])]))

    def rows(self, map_ids: torch.Tensor, nodes: torch.Tensor) -> torch.Tensor:
        """Bank rows of ``nodes`` [..., K] in maps ``map_ids`` [...] (or [..., 1]); -1 nodes
        give the zero row."""
        map_ids = map_ids.reshape(nodes.shape[:-1])
        flat = map_ids.reshape(-1).tolist()
        unknown = sorted(set(flat) - set(self.offsets))
        if unknown:
            raise KeyError(f"NodePanoramaBank: maps {unknown} are not in the bank {self.ids}")
        offset = torch.tensor([self.offsets[i] for i in flat], dtype=torch.int64)
        count = torch.tensor([self.counts[i] for i in flat], dtype=torch.int64)
        idx = nodes.reshape(len(flat), -1).to(torch.int64)
        if (idx >= count[:, None]).any():
            raise IndexError(
                f"NodePanoramaBank: node ids {idx.max().item()} beyond the map's "
                f"{count.min().item()} nodes"
            )
        out = torch.where(idx >= 0, idx + offset[:, None], len(self.pano) - 1)
        return out.reshape(nodes.shape)

    def gather(self, map_ids: torch.Tensor, nodes: torch.Tensor) -> torch.Tensor:
        """float32 [..., K, H, W, 4]: the panoramas of ``nodes`` (zeros where -1), on ``nodes``'
        device (the bank stays in host memory; only the gathered rows move)."""
        return self.pano[self.rows(map_ids.cpu(), nodes.cpu())].to(nodes.device)
