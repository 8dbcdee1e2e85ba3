"""The on-disk map store: each house's maps, rebuilt only when their inputs change.

Layout: ``<root>/<scene_id>/<kind>.npz`` plus ``<root>/<scene_id>/inputs.json`` holding the digest
of everything the maps depend on (the house, the maps config, the renderer's settings, the seed).
A stored map whose digest matches is loaded; anything else is rebuilt and written atomically.

Example:
    >>> store = MapStore("cache/maps", MapsConfig(), SimConfig())
    >>> maps = store.get(house, "house-0003", seed=0)       # builds once, then loads
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from topovln.io import atomic_write_text, file_digest
from topovln.maps.build import MapsConfig, build_maps, maps_key
from topovln.maps.topomap import TopoMap
from topovln.world.house import House
from topovln.world.mesh_scene import MeshScene
from topovln.world.navgrid import NavGrid


class MapStore:
    """Builds or loads the maps of houses under ``root``."""

    def __init__(
        self,
        root: str | Path,
        config: MapsConfig,
        sim_config,
        grid_cell: float = 0.05,
        agent_radius: float = 0.18,
    ):
        self.root = Path(root)
        self.config = config
        self.sim_config = sim_config
        self.grid_cell = grid_cell
        self.agent_radius = agent_radius
        self.built = 0  # houses built (not loaded) by this store, for logs and tests

    def _signature(self) -> dict:
        return {
            "sim": asdict(self.sim_config),
            "cell": self.grid_cell,
            "agent_radius": self.agent_radius,
        }

    def paths(self, scene_id: str) -> dict[str, Path]:
        return {kind: self.root / scene_id / f"{kind}.npz" for kind in self.config.kinds}

    def get(self, house: House | MeshScene, scene_id: str, seed: int = 0) -> dict[str, TopoMap]:
        """The maps of ``house`` (a house or a mesh scene; built with the simulator on first
        use)."""
        key = maps_key(house, self.config, self._signature(), seed)
        folder = self.root / scene_id
        inputs = folder / "inputs.json"
        paths = self.paths(scene_id)
        if inputs.exists() and all(p.exists() for p in paths.values()):
            try:
                stored = json.loads(inputs.read_text()).get("key")
            except json.JSONDecodeError:
                stored = None
            if stored == key:
                return {kind: TopoMap.load(p) for kind, p in paths.items()}
        from topovln.sim import Simulator  # SAPIEN only when a build is needed

        grid = NavGrid.from_scene(house, self.grid_cell, self.agent_radius)
        sim = Simulator(house, self.sim_config, grid)
        maps, _ = build_maps(house, sim, grid, self.config, seed, scene_id)
        for kind, topo in maps.items():
            topo.save(paths[kind])
        atomic_write_text(inputs, json.dumps({"key": key, "scene_id": scene_id}, indent=1))
        self.built += 1
        return maps


def node_feature_path(
    topo: TopoMap, map_file: str | Path, feature_digest: str, cache_dir: str | Path
) -> Path:
    """Where the node features of the map stored in ``map_file`` are cached for the extractor
    with digest ``feature_digest`` (float32 [N, F] ``.npy``, written by
    ``topovln.modules.features.map_features``); keyed by the map file's bytes, so a rebuilt map
    never reads stale features."""
    name = f"{topo.scene_id}-{topo.kind}-{file_digest(map_file)}-{feature_digest}.npy"
    return Path(cache_dir) / name
