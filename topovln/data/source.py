"""A dataset folder with its houses, maps and navigation grids, loaded on demand.

Example:
    >>> source = DatasetMaps("data/topovln-cpu", dataset_config, "cache/maps")  # doctest: +SKIP
    >>> source.maps("house-0000")["ag"].num_nodes  # doctest: +SKIP
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from topovln.data.config import DatasetConfig
from topovln.data.episode import Episode
from topovln.data.files import load_scene, load_split
from topovln.maps import MapStore, NodePanoramaBank, TopoMap
from topovln.world import House, MeshScene, NavGrid


class DatasetMaps:
    """The houses, maps and navigation grids of dataset folder `root`, built with `config` (the
    card's "config" block): maps come from the map store under `maps_cache`, built there if
    missing."""

    def __init__(
        self,
        root: str | os.PathLike[str],
        config: DatasetConfig,
        maps_cache: str | os.PathLike[str],
    ) -> None:
        self.root = Path(root)
        self.config = config
        self.store = MapStore(
            maps_cache,
            config.maps,
            config.sim,
            grid_cell=config.house.nav_cell,
            agent_radius=config.house.agent_radius,
        )
        self._houses: dict[str, House | MeshScene] = {}
        self._maps: dict[str, dict[str, TopoMap]] = {}
        self._grids: dict[str, NavGrid] = {}

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(self.config.maps.kinds)

    def house(self, scene_id: str) -> House | MeshScene:
        """The scene of ``scene_id``: a generated house or a mesh scene (see ``load_scene``)."""
        if scene_id not in self._houses:
            cfg = self.config
            self._houses[scene_id] = load_scene(self.root, scene_id, cfg.scenes_dir, cfg.mesh)
        return self._houses[scene_id]

    def maps(self, scene_id: str) -> dict[str, TopoMap]:
        if scene_id not in self._maps:
            self._maps[scene_id] = self.store.get(
                self.house(scene_id), scene_id, self.config.maps_seed
            )
        return self._maps[scene_id]

    def map_id(self, scene_id: str) -> int:
        """The id of the house's maps in ``("map", "id")`` and panorama banks: its seed."""
        return int(self.house(scene_id).seed)

    def panorama_bank(
        self,
        scenes: Iterable[str],
        kind: str,
        depth_scale: float,
        size: tuple[int, int] | None = None,
    ) -> NodePanoramaBank:
        """The node panoramas of the ``kind`` maps of ``scenes``, by map id."""
        return NodePanoramaBank(
            {self.map_id(s): self.maps(s)[kind] for s in scenes}, depth_scale, size
        )

    def map_file(self, scene_id: str, kind: str) -> Path:
        return self.store.paths(scene_id)[kind]

    def grid(self, scene_id: str) -> NavGrid:
        if scene_id not in self._grids:
            h = self.config.house
            self._grids[scene_id] = NavGrid.from_scene(
                self.house(scene_id), h.nav_cell, h.agent_radius
            )
        return self._grids[scene_id]

    def episodes(self, split: str) -> list[Episode]:
        return load_split(self.root, split)
