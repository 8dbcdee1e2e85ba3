"""One real, tiny dataset build (real houses, real SAPIEN-built maps) shared by the tests.

The build goes through the command line (`topovln data build --preset cpu`), with the cpu preset
swapped for a tiny configuration: three small houses (one per house-holding split), a few paths.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from topovln.data.config import DatasetConfig
from topovln.maps import ExplorationConfig, MapsConfig
from topovln.sim import PanoramaConfig, SimConfig
from topovln.world import HouseConfig


def tiny_config(maps_cache: str | Path) -> DatasetConfig:
    return DatasetConfig(
        train_houses=1,
        val_unseen_houses=1,
        test_houses=1,
        train_paths=4,
        val_seen_paths=2,
        val_unseen_paths=2,
        test_paths=2,
        house=HouseConfig(min_area=40.0, max_area=60.0),
        min_geodesic=3.0,
        maps=MapsConfig(
            exploration=ExplorationConfig(n_trajectories=2, waypoints_per_trajectory=4)
        ),
        sim=SimConfig(pano=PanoramaConfig(height=8, width=24)),
        maps_cache=str(maps_cache),
    )


@pytest.fixture(scope="session")
def make_tiny_config():
    """``make_tiny_config(maps_cache) -> DatasetConfig`` (the tiny build's settings)."""
    return tiny_config


@pytest.fixture(scope="session")
def tiny(tmp_path_factory) -> tuple[DatasetConfig, Path, dict]:
    """(config, dataset folder, card) of the shared tiny build, made by `topovln data build`."""
    from topovln.cli import main
    from topovln.data.files import load_card

    root = tmp_path_factory.mktemp("dataset")
    config = tiny_config(root / "maps")
    out = root / "tiny"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(DatasetConfig, "preset", classmethod(lambda cls, name: config))
        assert main(["data", "build", "--preset", "cpu", "--out", str(out), "--seed", "3"]) == 0
    return config, out, load_card(out)


@pytest.fixture(scope="session")
def tiny_maps(tiny) -> dict:
    """scene id -> {kind: TopoMap} of the tiny build (loaded from its map cache)."""
    from topovln.data.files import load_scene

    config, out, card = tiny
    store = config.map_store()
    scenes = {s for split in card["splits"].values() for s in split["scenes"]}
    maps = {s: store.get(load_scene(out, s), s, config.maps_seed) for s in sorted(scenes)}
    assert store.built == 0, "the build should have cached every map"
    return maps
