"""Recipe validation: types, Literal choices, nesting, overrides, presets, dump/load round trip."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import pytest
import yaml

from topovln.recipes import (
    Recipe,
    RecipeError,
    TrackingConfig,
    dump_recipe,
    load_recipe,
    register_job,
)


@dataclass
class Sim:
    """Toy nested section."""

    width: int = 64
    fov: float = 90.0
    shader: Literal["minimal", "default"] = "minimal"

    def __post_init__(self) -> None:
        if self.width <= 0:
            raise ValueError(f"width must be > 0, got {self.width}")


@dataclass
class ToyConfig:
    """Toy job config covering every supported kind of field."""

    rooms: int
    sim: Sim = field(default_factory=Sim)
    scales: tuple[float, float] = (1.0, 2.0)
    tags: list[str] = field(default_factory=list)
    weights: dict[str, float] = field(default_factory=dict)
    checkpoint: str | None = None

    @classmethod
    def preset(cls, name: str) -> ToyConfig:
        if name == "cpu":
            return cls(rooms=2, sim=Sim(width=32))
        raise ValueError(f"no preset {name!r} for ToyConfig; available: cpu")


@dataclass
class PlainConfig:
    """A config without presets."""

    count: int = 1


@register_job("toy_recipes", config=ToyConfig)
def toy_job(recipe: Recipe[ToyConfig], run: object) -> dict:
    return {"rooms": recipe.config.rooms}


@register_job("plain_recipes", config=PlainConfig)
def plain_job(recipe: Recipe[PlainConfig], run: object) -> dict:
    return {}


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "toy.yaml"
    path.write_text(textwrap.dedent(text))
    return path


BASE = """\
job: toy_recipes
name: toy
rooms: 3
"""


def error(tmp_path: Path, text: str, overrides: list[str] = ()) -> str:
    with pytest.raises(RecipeError) as info:
        load_recipe(write(tmp_path, text), overrides)
    message = str(info.value)
    assert "\n" not in message
    assert str(tmp_path / "toy.yaml") in message
    return message


def test_valid_recipe_builds_typed_dataclasses(tmp_path):
    recipe = load_recipe(
        write(
            tmp_path,
            BASE + "seed: 5\nsim: {fov: 100, shader: default}\nscales: [1, 2.5]\n"
            "weights: {a: 1, b: 3e-4}\ntracking: {backends: [csv]}\n",
        )
    )
    assert recipe.job == "toy_recipes" and recipe.name == "toy" and recipe.seed == 5
    config = recipe.config
    assert config == ToyConfig(
        rooms=3,
        sim=Sim(fov=100.0, shader="default"),
        scales=(1.0, 2.5),
        weights={"a": 1, "b": 3e-4},
    )
    assert type(config.sim.fov) is float and type(config.scales[0]) is float
    assert recipe.tracking == TrackingConfig(backends=["csv"])
    assert recipe.runs_dir == "runs" and recipe.source == str(tmp_path / "toy.yaml")


def test_unknown_nested_key_names_path_value_and_suggests(tmp_path):
    message = error(tmp_path, BASE + "sim: {widht: 128}\n")
    assert "sim.widht: unknown key (value 128)" in message
    assert "did you mean 'width'?" in message
    assert "valid keys under sim: width, fov, shader" in message


def test_unknown_top_level_key_lists_common_and_job_keys(tmp_path):
    message = error(tmp_path, BASE + "seeds: 3\n")
    assert "seeds: unknown key" in message and "did you mean 'seed'?" in message
    assert "job, name, preset, seed, tracking, runs_dir, rooms, sim" in message


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("rooms: four", "rooms: expected int, got str 'four'"),
        ("rooms: 2.5", "rooms: expected int, got float 2.5"),
        ("rooms: true", "rooms: expected int, got bool True"),
        ("sim: {fov: yes}", "sim.fov: expected float, got bool True"),
        ("name: 2024", "name: expected str, got int 2024 (quote it"),
        ("tags: a", "tags: expected list[str], got str 'a'"),
        ("tags: [a, 3]", "tags[1]: expected str, got int 3"),
        ("scales: [1, 2, 3]", "scales: expected 2 items (tuple[float, float]), got 3"),
        ("weights: {a: x}", "weights.a: expected float, got str 'x'"),
        ("sim: 3", "sim: expected a section of keys (Sim), got int 3"),
        ("checkpoint: 3", "checkpoint: expected str, got int 3"),
    ],
)
def test_wrong_types_are_named(tmp_path, line, expected):
    assert expected in error(tmp_path, BASE + line + "\n")


def test_literal_choices(tmp_path):
    message = error(tmp_path, BASE + "tracking: {mode: ofline}\n")
    assert "tracking.mode: 'ofline' is not one of 'auto', 'offline', 'online'" in message
    assert "did you mean 'offline'?" in message
    assert "'fast' is not one of 'minimal', 'default'" in error(
        tmp_path, BASE + "sim: {shader: fast}\n"
    )
    assert "tracking.backends[0]: 'tensorboard' is not one of 'csv', 'wandb'" in error(
        tmp_path, BASE + "tracking: {backends: [tensorboard]}\n"
    )


def test_missing_required_and_post_init_errors(tmp_path):
    assert "rooms: missing required key (int)" in error(tmp_path, "job: toy_recipes\nname: x\n")
    assert "name: missing required key (str)" in error(tmp_path, "job: toy_recipes\nrooms: 1\n")
    assert "sim: width must be > 0, got -1" in error(tmp_path, BASE + "sim: {width: -1}\n")
    assert "backends lists a backend twice" in error(
        tmp_path, BASE + "tracking: {backends: [csv, csv]}\n"
    )
    assert "name must be letters" in error(tmp_path, BASE.replace("name: toy", "name: a b"))


def test_unknown_job_and_bad_yaml(tmp_path):
    assert "job: unknown job 'toy_recipe' (did you mean 'toy_recipes'?)" in error(
        tmp_path, "job: toy_recipe\nname: x\n"
    )
    assert "job: missing required key" in error(tmp_path, "name: x\n")
    assert "invalid YAML at line 2, column 8: mapping values are not allowed here" in error(
        tmp_path, "job: toy_recipes\nname: a: b\n"
    )
    assert "a recipe is a mapping of keys" in error(tmp_path, "- a\n- b\n")


def test_overrides_parse_yaml_values_and_create_sections(tmp_path):
    path = write(tmp_path, BASE)
    recipe = load_recipe(
        path,
        ["sim.width=128", "sim.fov=1e-1", "tags=[a, b]", "seed=7", "tracking.backends=[csv]"],
    )
    assert recipe.config.sim == Sim(width=128, fov=0.1)
    assert recipe.config.tags == ["a", "b"] and recipe.seed == 7
    assert recipe.tracking.backends == ["csv"]
    assert load_recipe(path, ["checkpoint=null"]).config.checkpoint is None


def test_bad_overrides(tmp_path):
    message = error(tmp_path, BASE, ["sim.widht=3"])
    assert "(with sim.widht=3)" in message and "sim.widht: unknown key" in message
    assert "override 'seed' is not of the form dotted.key=value" in error(tmp_path, BASE, ["seed"])
    assert "override 'rooms.x=1': rooms is 3, not a section" in error(tmp_path, BASE, ["rooms.x=1"])


def test_preset_is_the_base_and_file_keys_override_it(tmp_path):
    recipe = load_recipe(
        write(tmp_path, "job: toy_recipes\nname: toy\npreset: cpu\nsim: {fov: 100}\n")
    )
    assert recipe.preset == "cpu"
    assert recipe.config == ToyConfig(rooms=2, sim=Sim(width=32, fov=100.0))
    overridden = load_recipe(tmp_path / "toy.yaml", ["rooms=9"])
    assert overridden.config.rooms == 9 and overridden.config.sim.width == 32


def test_preset_errors(tmp_path):
    assert "preset: no preset 'paper' for ToyConfig; available: cpu" in error(
        tmp_path, BASE + "preset: paper\n"
    )
    assert "preset: 'gpu' is not one of 'cpu', 'paper'" in error(tmp_path, BASE + "preset: gpu\n")
    assert "job 'plain_recipes' has no presets" in error(
        tmp_path, "job: plain_recipes\nname: p\npreset: cpu\n"
    )


def test_dump_load_round_trip(tmp_path):
    recipe = load_recipe(
        write(
            tmp_path,
            "job: toy_recipes\nname: toy\npreset: cpu\nscales: [0.5, 1e-3]\n"
            "weights: {x: 2}\ntags: [q]\nseed: 11\n",
        )
    )
    text = dump_recipe(recipe)
    data = yaml.safe_load(text)
    assert list(data)[:6] == ["job", "name", "preset", "seed", "tracking", "runs_dir"]
    assert data["sim"] == {"width": 32, "fov": 90.0, "shader": "minimal"}
    again = tmp_path / "again.yaml"
    again.write_text(text)
    assert load_recipe(again) == recipe


def test_register_job_rejects_clashing_fields_and_second_function():
    @dataclass
    class Clash:
        seed: int = 0

    with pytest.raises(TypeError, match="clash with common recipe keys"):
        register_job("clash", config=Clash)
    with pytest.raises(TypeError, match="already registered"):
        register_job("toy_recipes", config=ToyConfig)(lambda recipe, run: {})
