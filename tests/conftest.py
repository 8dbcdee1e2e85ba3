"""Shared by every test: one torch thread, and the synthetic planner dataset and training settings
of the planner training and evaluation tests."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
import torch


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
