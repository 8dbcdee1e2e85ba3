"""Shared by every test: one torch thread; the synthetic planner dataset and training settings of
the planner training and evaluation tests; one real, tiny dataset build (real houses, real
SAPIEN-built maps) through the command line (`topovln data build --preset cpu` with the preset
swapped for three small houses, one per house-holding split, and a few paths)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
import torch

from topovln.data.config import DatasetConfig
from topovln.maps import ExplorationConfig, MapsConfig
from topovln.sim import PanoramaConfig, SimConfig
from topovln.world import HouseConfig


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread():
    """Tiny models run far faster on one thread when other processes share the two cores.

    Session scope, so that module- and session-scoped fixtures (trained models, built maps) run on
    one thread too; the previous count comes back when the session ends."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


# The planner fixtures import topovln.train when used, not when a test session starts.


@pytest.fixture
def fail_on_second_call(monkeypatch) -> Callable[[Any, str, str], list]:
    """``fail_on_second_call(module, name, message)``: ``module.name`` raises
    ``RuntimeError(message)`` on its second call (a crash after the first epoch or iteration);
    the other calls run the real function. Returns the list that grows by one per call."""

    def patch(module: Any, name: str, message: str) -> list:
        real, calls = getattr(module, name), []

        def wrapper(*args, **kwargs):
            calls.append(1)
            if len(calls) == 2:
                raise RuntimeError(message)
            return real(*args, **kwargs)

        monkeypatch.setattr(module, name, wrapper)
        return calls

    return patch


@pytest.fixture(scope="session")
def synthetic_planner_dataset(tmp_path_factory) -> Callable[[str, int], Path]:
    """make(name, seed): a new temporary folder (named after `name`) holding the synthetic planner
    dataset of `seed` in data/ and its maps in maps/ (topovln.train.planner_synthetic)."""
    from topovln.train.planner_synthetic import synthetic_config, write_synthetic_dataset

    def make(name: str, seed: int) -> Path:
        root = tmp_path_factory.mktemp(name)
        write_synthetic_dataset(root / "data", root / "maps", synthetic_config(), seed=seed)
        return root

    return make


@pytest.fixture(scope="session")
def planner_train_config() -> Callable[..., Any]:
    """make(root, **overrides): the cpu PlannerTrainConfig for the synthetic dataset in `root`:
    two epochs of batches of 8, pixel node features cached in root/feat, torch threads left as
    they are."""
    from topovln.modules.features import FeatureConfig
    from topovln.train.planner import PlannerTrainConfig

    def make(root: Path, **overrides: Any) -> PlannerTrainConfig:
        base = dict(
            dataset=str(root / "data"),
            maps_cache=str(root / "maps"),
            epochs=2,
            batch_size=8,
            lr=3e-3,
            threads=0,
            features=FeatureConfig.preset("cpu", backbone="pixels", cache_dir=str(root / "feat")),
        )
        return replace(PlannerTrainConfig.preset("cpu"), **{**base, **overrides})

    return make


@pytest.fixture(scope="session")
def torchrun() -> Callable[..., Any]:
    """run(*args, cwd): `python -m torch.distributed.run --standalone --nproc_per_node 2 ARGS`
    with one thread a rank and this checkout importable; fails the test when it fails."""
    import os
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]),
    }
    launcher = [sys.executable, "-m", "torch.distributed.run", "--standalone"]

    def run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
        cmd = [*launcher, "--nproc_per_node", "2", *args]
        done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
        return done

    return run


@pytest.fixture(scope="session")
def planner_recipe(synthetic_planner_dataset, tmp_path_factory) -> Callable[..., Path]:
    """make(name, **keys): a planner_train recipe file (csv tracking, one thread, pixel
    features, the tiny planner) over a new synthetic dataset folder, whose runs/ holds its runs;
    `keys` add or replace top-level recipe keys."""
    import yaml

    from topovln.train.planner_synthetic import TINY_PLANNER

    def make(name: str, **keys: Any) -> Path:
        root = synthetic_planner_dataset(f"planner-{name}", seed=0)
        text = {
            "job": "planner_train",
            "name": name,
            "preset": "cpu",
            "runs_dir": str(root / "runs"),
            "tracking": {"backends": ["csv"]},
            "dataset": str(root / "data"),
            "maps_cache": str(root / "maps"),
            "threads": 1,
            "features": {"backbone": "pixels", "cache_dir": str(root / "feat")},
            "planner": TINY_PLANNER,
            **keys,
        }
        path = root / f"{name}.yaml"
        path.write_text(yaml.safe_dump(text))
        return path

    return make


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


def tiny_e2e_config(vocab_size: int, variant: str = "seq2seq"):
    """A narrow end-to-end agent for the tiny dataset's 16 x 48 panoramas (16 x 12 views)."""
    from topovln.modules.e2e import E2EConfig

    return E2EConfig.preset(
        "cpu",
        variant=variant,
        vocab_size=vocab_size,
        pano_height=16,
        pano_width=48,
        rgb_channels=(8, 8),
        depth_channels=(8, 8),
        rgb_dim=16,
        depth_dim=8,
        hidden=32,
        instr_hidden=16,
        word_dim=16,
        prev_action_dim=8,
    )


@pytest.fixture(scope="session")
def make_tiny_e2e_config():
    """``make_tiny_e2e_config(vocab_size, variant) -> E2EConfig`` for the tiny dataset."""
    return tiny_e2e_config


@pytest.fixture(scope="session")
def vln_setup(tiny, tmp_path_factory) -> dict[str, Any]:
    """The tiny dataset with untrained agent parts: a cmtp planner checkpoint trained on "both"
    map kinds (pixel node features, computed into the feature cache) and a C_high for 16 x 48
    panoramas and an untrained Seq2Seq agent for them. Keys: config (DatasetConfig), data, maps,
    feat, planner, controller, e2e, pano."""
    from topovln.data.files import load_vocab
    from topovln.data.source import DatasetMaps
    from topovln.modules.controller import ControllerConfig, HighLevelController
    from topovln.modules.controller.checkpoint import save_controller
    from topovln.modules.e2e import build_e2e_model, save_e2e
    from topovln.modules.features import FeatureConfig, build_extractor, map_features
    from topovln.modules.planner import PlannerConfig, build_planner
    from topovln.modules.planner.checkpoint import planner_state, save_planner_checkpoint

    config, data, card = tiny
    root = tmp_path_factory.mktemp("vln")
    fcfg = FeatureConfig.preset("cpu", backbone="pixels", cache_dir=str(root / "feat"))
    extractor = build_extractor(fcfg)
    source = DatasetMaps(data, config, config.maps_cache)
    for split in ("val_seen", "val_unseen"):
        for scene in card["splits"][split]["scenes"]:
            for kind in ("ag", "predefined"):
                map_features(
                    source.maps(scene)[kind],
                    source.map_file(scene, kind),
                    extractor,
                    fcfg.cache_dir,
                )
    vocab = load_vocab(data)
    pcfg = PlannerConfig.preset(
        "cpu", variant="cmtp", vocab_size=len(vocab.words), node_feat_dim=extractor.dim
    )
    planner = root / "cmtp.pt"
    state = planner_state(build_planner(pcfg).eval(), fcfg, extractor.digest, "both", vocab)
    save_planner_checkpoint(planner, state)
    ccfg = ControllerConfig.preset("cpu", pano_height=16, pano_width=48)
    controller = save_controller(root / "controller.pt", ccfg, HighLevelController(ccfg).eval())
    ecfg = tiny_e2e_config(len(vocab.words))
    e2e = save_e2e(
        root / "seq2seq.pt", ecfg, build_e2e_model(ecfg).eval(), {"vocab_digest": vocab.digest}
    )
    return {
        "config": config,
        "data": data,
        "maps": config.maps_cache,
        "feat": fcfg.cache_dir,
        "digest": extractor.digest,
        "planner": planner,
        "controller": controller,
        "e2e": e2e,
        "pano": (16, 48),
        "root": root,
    }
