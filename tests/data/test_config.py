"""Dataset configuration: presets, disjoint house seeds per split, validation messages."""

from dataclasses import replace

import pytest

from topovln.data.config import DatasetConfig
from topovln.recipes import load_recipe


@pytest.mark.parametrize("name", ["cpu", "paper"])
def test_no_house_in_train_and_an_unseen_split(name):
    cfg = DatasetConfig.preset(name)
    train = set(cfg.house_seeds("train"))
    assert set(cfg.house_seeds("val_seen")) == train
    unseen, test = set(cfg.house_seeds("val_unseen")), set(cfg.house_seeds("test"))
    assert not train & unseen and not train & test and not unseen & test
    assert len(train) == cfg.train_houses and len(unseen) == cfg.val_unseen_houses


def test_disjoint_even_at_the_largest_split_sizes():
    cfg = DatasetConfig(
        train_houses=9999,
        val_unseen_houses=9999,
        test_houses=9999,
        val_unseen_paths=1,
        test_paths=1,
        house_seed=7,
    )
    seeds = [set(cfg.house_seeds(s)) for s in ("train", "val_unseen", "test")]
    assert sum(map(len, seeds)) == len(set.union(*seeds)) == 3 * 9999


def test_preset_sizes():
    cpu, paper = DatasetConfig.preset("cpu"), DatasetConfig.preset("paper")
    per = cpu.instructions_per_path
    assert (cpu.train_paths * per, cpu.val_seen_paths * per) == (252, 72)
    assert paper.train_houses == 61 and paper.val_unseen_houses == 11
    assert round(paper.train_paths * per, -2) == 10800
    assert round(paper.val_seen_paths * per, -2) == 800
    assert round(paper.val_unseen_paths * per, -2) == 1800
    assert sum(paper.paths_per_house("train")) == paper.train_paths
    assert max(paper.paths_per_house("train")) - min(paper.paths_per_house("train")) <= 1
    with pytest.raises(ValueError, match="'gpu'"):
        DatasetConfig.preset("gpu")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"train_houses": 0}, r"train_houses=0: expected 1\.\.9999"),
        ({"test_houses": 0}, r"test_paths=28: expected 0, since the split has no houses"),
        ({"min_geodesic": 25.0}, r"min_geodesic=25.0: expected metres in \(0, max_geodesic"),
        ({"node_max_snap": 0.0}, r"node_max_snap=0.0: expected metres > 0"),
        ({"max_tokens": 0}, r"max_tokens=0: expected an int >= 1"),
        ({"goal_radius": float("nan")}, r"goal_radius=nan: expected a finite float"),
    ],
)
def test_validation_names_field_value_and_rule(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DatasetConfig(**kwargs)


def test_recipe_and_presets():
    recipe = load_recipe("recipes/dataset.yaml")
    assert recipe.job == "dataset" and recipe.config.dataset == DatasetConfig.preset("cpu")
    paper = load_recipe("recipes/dataset.yaml", ["preset=paper", "dataset.test_paths=5"])
    assert paper.config.dataset.train_houses == 61 and paper.config.dataset.test_paths == 5
    assert paper.config.dataset.sim.pano.width == 576


def test_the_183_house_benchmark_shares_its_unseen_houses_with_the_r2r_scale_one():
    base = load_recipe("recipes/dataset_r2r.yaml").config.dataset
    more = load_recipe("recipes/dataset_r2r_183.yaml").config.dataset
    assert more.houses("train") == 3 * base.houses("train")
    assert more.house_seeds("train")[: base.houses("train")] == base.house_seeds("train")
    # About the same paths per train house; the same unseen houses and paths (so the same
    # episodes: random streams are per split and house).
    pairs = zip(more.paths_per_house("train")[:61], base.paths_per_house("train"), strict=True)
    assert all(abs(a - b) <= 1 for a, b in pairs)
    for split in ("val_unseen", "test"):
        assert more.house_seeds(split) == base.house_seeds(split)
        assert more.paths_per_house(split) == base.paths_per_house(split)
    assert replace(more, train_houses=61, train_paths=3606, val_seen_paths=260) == base


def test_the_61_house_benchmark_with_three_times_the_paths_keeps_every_house_and_val_split():
    base = load_recipe("recipes/dataset_r2r.yaml").config.dataset
    more = load_recipe("recipes/dataset_r2r_61x3.yaml").config.dataset
    for split in ("train", "val_seen", "val_unseen", "test"):
        assert more.house_seeds(split) == base.house_seeds(split)
    assert sum(more.paths_per_house("train")) == 3 * sum(base.paths_per_house("train"))
    for split in ("val_seen", "val_unseen", "test"):
        assert more.paths_per_house(split) == base.paths_per_house(split)
    assert replace(more, train_paths=3606) == base
