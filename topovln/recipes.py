"""Typed recipes: YAML files validated into dataclasses, with `key.sub=value` overrides.

A recipe names a registered job and holds the job's own sections next to a few common keys:

    job: quickstart            # a registered job (see JOB_MODULES / register_job)
    name: quickstart           # run name: the run directory is runs/<name>-<time>/
    preset: cpu                # optional: start from the job config's preset, then apply the file
    seed: 0
    tracking: {backends: [csv, wandb], project: topovln, mode: auto}
    runs_dir: runs
    house: {rooms: 4}          # ...the job config's own fields

Example:
    >>> recipe = load_recipe("recipes/quickstart.yaml", ["seed=3", "tracking.backends=[csv]"])
    >>> recipe.seed, recipe.config  # doctest: +SKIP
    (3, QuickstartConfig(...))

A job is a function registered with its config dataclass:

    @register_job("quickstart", config=QuickstartConfig)
    def run(recipe: Recipe[QuickstartConfig], run: Run) -> dict: ...

and a line in JOB_MODULES lets `get_job` import its module only when that job is used.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import re
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, Literal, TypeVar

import yaml

from topovln.errors import RecipeError

if TYPE_CHECKING:
    from topovln.tracking import Run

__all__ = [
    "JOB_MODULES",
    "Job",
    "Recipe",
    "RecipeError",
    "TrackingConfig",
    "build",
    "dump_recipe",
    "get_job",
    "known_jobs",
    "load_recipe",
    "read_yaml",
    "recipe_from_dict",
    "recipe_to_dict",
    "register_job",
    "to_plain",
]

C = TypeVar("C")
Preset = Literal["cpu", "paper"]

# Job name -> module whose import registers that job with @register_job. Add one line per job.
JOB_MODULES: dict[str, str] = {
    "quickstart": "topovln.jobs.quickstart",
    "maps": "topovln.jobs.maps",
    "dataset": "topovln.jobs.dataset",
    "planner_train": "topovln.jobs.planner",
    "planner_eval": "topovln.jobs.planner",
    "features_pretrain": "topovln.jobs.planner",
    "controller_dagger": "topovln.jobs.controller",
    "vln_eval": "topovln.jobs.vln",
    "controller_eval": "topovln.jobs.controller",
    "e2e_dagger": "topovln.jobs.e2e",
}

_REGISTRY: dict[str, Job] = {}


@dataclass
class TrackingConfig:
    """Where a run's metrics go (see topovln.tracking).

    Fields:
        backends: loggers, among "csv" (files under the run directory) and "wandb"; may be empty.
        project: wandb project name.
        mode: wandb mode; "auto" is online when wandb credentials are configured (WANDB_API_KEY,
            or a ~/.netrc entry for the wandb host) and offline otherwise; WANDB_MODE, when set,
            takes precedence over "auto".
    """

    backends: list[Literal["csv", "wandb"]] = field(default_factory=lambda: ["csv", "wandb"])
    project: str = "topovln"
    mode: Literal["auto", "offline", "online"] = "auto"

    def __post_init__(self) -> None:
        if len(set(self.backends)) != len(self.backends):
            raise ValueError(f"backends lists a backend twice: {self.backends}")
        if not self.project:
            raise ValueError("project must be a non-empty string")


_RUN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


@dataclass
class Recipe(Generic[C]):
    """A validated recipe: the common keys plus `config`, the job's own config dataclass.

    Fields:
        job: name of the registered job that runs this recipe.
        name: run name (letters, digits, '.', '_', '-'); the run directory is
            `<runs_dir>/<name>-<YYYYmmdd-HHMMSS>/`.
        config: the job's config, built from the recipe's other top-level keys.
        preset: the job config preset the file's keys were applied on ("cpu" or "paper"), if any.
        seed: seed for every random generator of the run.
        tracking: logging backends (TrackingConfig).
        runs_dir: folder that receives run directories, relative to the working directory.
        source: the file the recipe was read from (for messages; not saved, not compared).
    """

    job: str
    name: str
    config: C
    preset: Preset | None = None
    seed: int = 0
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    runs_dir: str = "runs"
    source: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not _RUN_NAME.fullmatch(self.name):
            raise ValueError(
                f"name must be letters, digits, '.', '_' or '-' (it names a folder), "
                f"got {self.name!r}"
            )
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")


# Top-level keys every recipe may have; a job config must not use these names for its fields.
COMMON_KEYS = ("job", "name", "preset", "seed", "tracking", "runs_dir")


@dataclass(frozen=True)
class Job:
    """A registered job: `run(recipe, run) -> summary metrics`, configured by `config`."""

    name: str
    config: type
    run: Callable[[Recipe[Any], Run], Mapping[str, Any]]
    # Whether the job runs under `torchrun --nproc_per_node N` (data-parallel training).
    distributed: bool = False


def register_job(
    name: str, *, config: type, distributed: bool = False
) -> Callable[[Callable], Callable]:
    """Register the decorated function as job `name`, configured by the dataclass `config`;
    `distributed`: the job may run as several processes under torchrun (topovln.distributed).

    Example:
        >>> @register_job("hello", config=HelloConfig)  # doctest: +SKIP
        ... def run(recipe: Recipe[HelloConfig], run: Run) -> dict:
        ...     return {"greeted": recipe.config.count}
    """
    if not dataclasses.is_dataclass(config):
        raise TypeError(f"job {name!r}: config must be a dataclass, got {config!r}")
    clash = sorted({f.name for f in dataclasses.fields(config)} & set(COMMON_KEYS))
    if clash:
        raise TypeError(f"job {name!r}: config fields {clash} clash with common recipe keys")

    def decorator(func: Callable) -> Callable:
        previous = _REGISTRY.get(name)
        if previous is not None and _qualname(previous.run) != _qualname(func):
            raise TypeError(f"job {name!r} is already registered by {_qualname(previous.run)}")
        _REGISTRY[name] = Job(name, config, func, distributed)
        return func

    return decorator


def _qualname(func: Callable) -> str:
    return f"{func.__module__}.{func.__qualname__}"


def known_jobs() -> list[str]:
    """Names of all jobs, registered or importable through JOB_MODULES."""
    return sorted(set(JOB_MODULES) | set(_REGISTRY))


def get_job(name: str) -> Job:
    """The job registered as `name`, importing its module from JOB_MODULES on first use."""
    if name not in _REGISTRY and name in JOB_MODULES:
        importlib.import_module(JOB_MODULES[name])
        if name not in _REGISTRY:
            raise RuntimeError(f"module {JOB_MODULES[name]} did not register job {name!r}")
    if name not in _REGISTRY:
        raise ValueError(f"unknown job {name!r}{_suggest(name, known_jobs())}")
    return _REGISTRY[name]


# --- loading ---------------------------------------------------------------------------------


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads `3e-4` as a float (YAML 1.2); YAML 1.1 would give a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def read_yaml(text: str, source: str) -> Any:
    """Parse YAML text; a syntax error becomes a one-line RecipeError naming `source` and line."""
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise RecipeError(f"{source}: invalid YAML{where}: {problem}") from None


def load_recipe(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Recipe[Any]:
    """Read, override and validate a recipe file.

    `overrides` are `dotted.key=value` strings; the value is parsed as YAML (`3`, `0.5`, `[a, b]`,
    `null`) and creates missing sections. Errors raise RecipeError naming the file, the key path,
    the value and what is allowed.
    """
    path = Path(path)
    source = str(path) + (f" (with {' '.join(overrides)})" if overrides else "")
    data = read_yaml(path.read_text(encoding="utf-8"), str(path))
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise RecipeError(f"{path}: a recipe is a mapping of keys, got {_show(data)}")
    for item in overrides:
        _apply_override(data, item, source)
    recipe = recipe_from_dict(data, source)
    recipe.source = str(path)
    return recipe


def recipe_from_dict(data: Mapping[str, Any], source: str) -> Recipe[Any]:
    """Validate a recipe given as a mapping (what `load_recipe` does after reading the file)."""
    if "job" not in data:
        choices = f" (one of {', '.join(known_jobs())})" if known_jobs() else ""
        raise RecipeError(f"{source}: job: missing required key{choices}")
    if not isinstance(data["job"], str):
        raise RecipeError(f"{source}: job: expected str, got {_show(data['job'])}")
    try:
        job = get_job(data["job"])
    except ValueError as e:
        raise RecipeError(f"{source}: job: {e}") from None
    config_keys = [f.name for f in dataclasses.fields(job.config) if f.init]
    for key in data:
        if key not in COMMON_KEYS and key not in config_keys:
            raise _unknown_key(source, "", key, data[key], [*COMMON_KEYS, *config_keys])
    common = {k: v for k, v in data.items() if k in COMMON_KEYS}
    sections = {k: v for k, v in data.items() if k not in COMMON_KEYS}
    base = None
    preset = common.get("preset")
    if preset is not None:
        _check(Preset, preset, "preset", source)
        if not hasattr(job.config, "preset"):
            raise RecipeError(f"{source}: preset: job {job.name!r} has no presets, got {preset!r}")
        try:
            base = job.config.preset(preset)
        except ValueError as e:
            raise RecipeError(f"{source}: preset: {e}") from None
    config = build(job.config, sections, source, base=base)
    return build(Recipe, {**common, "config": config}, source)


def _apply_override(data: dict[str, Any], item: str, source: str) -> None:
    key, sep, text = item.partition("=")
    if not sep or not key or any(not part for part in key.split(".")):
        raise RecipeError(f"{source}: override {item!r} is not of the form dotted.key=value")
    value = read_yaml(text, f"override {item!r}")
    *parents, last = key.split(".")
    node = data
    for i, part in enumerate(parents):
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            where = ".".join(parents[: i + 1])
            raise RecipeError(
                f"{source}: override {item!r}: {where} is {_show(child)}, not a section"
            )
        node = child
    node[last] = value


# --- building dataclasses from type hints ----------------------------------------------------

T = TypeVar("T")


def build(cls: type[T], data: Any, source: str, path: str = "", base: T | None = None) -> T:
    """Build dataclass `cls` from plain data (nested dicts and lists), checking every type.

    Fields missing from `data` come from `base` (a `cls` instance, e.g. a preset) or from the
    field defaults. Raises RecipeError naming `source` and the dotted key path.
    """
    return _build(cls, data, source, path, base)


def _build(tp: Any, value: Any, source: str, path: str, base: Any = None) -> Any:
    origin = typing.get_origin(tp) or (tp if tp in (list, tuple, dict) else None)
    args = typing.get_args(tp) or {list: (Any,), tuple: (Any, ...), dict: (Any, Any)}.get(origin)
    if dataclasses.is_dataclass(tp):
        return _build_dataclass(tp, value, source, path, base)
    if tp is Any or isinstance(tp, TypeVar):
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        if len(options) == 1:
            return _build(options[0], value, source, path, base)
        for option in options:
            try:
                return _build(option, value, source, path, base)
            except RecipeError:
                continue
        raise _type_error(source, path, value, tp)
    if origin is Literal:
        return _check(tp, value, path, source)
    if origin is list:
        if not isinstance(value, list):
            raise _type_error(source, path, value, tp)
        return [_build(args[0], v, source, f"{path}[{i}]") for i, v in enumerate(value)]
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise _type_error(source, path, value, tp)
        if len(args) == 2 and args[1] is Ellipsis:
            items = args[:1] * len(value)
        elif len(args) != len(value):
            raise RecipeError(
                f"{source}: {path}: expected {len(args)} items ({_type_name(tp)}), "
                f"got {len(value)}: {_show(value)}"
            )
        else:
            items = args
        return tuple(
            _build(t, v, source, f"{path}[{i}]")
            for i, (t, v) in enumerate(zip(items, value, strict=True))
        )
    if origin is dict:
        if not isinstance(value, dict):
            raise _type_error(source, path, value, tp)
        out = {}
        for k, v in value.items():
            key = _build(args[0], k, source, f"{path} key")
            out[key] = _build(args[1], v, source, _join(path, str(k)))
        return out
    if tp is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        raise _type_error(source, path, value, tp)
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise _type_error(source, path, value, tp)
    if tp is bool or tp is str:
        if isinstance(value, tp):
            return value
        raise _type_error(source, path, value, tp)
    if tp is Path:
        if isinstance(value, str):
            return Path(value)
        raise _type_error(source, path, value, tp)
    raise TypeError(f"{source}: {path}: recipes cannot hold fields of type {tp!r}")


def _build_dataclass(cls: type, value: Any, source: str, path: str, base: Any) -> Any:
    if not isinstance(value, dict):
        raise _type_error(source, path, value, cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    hints = typing.get_type_hints(cls)
    for key in value:
        if key not in fields:
            raise _unknown_key(source, path, key, value[key], list(fields))
    if not isinstance(base, cls):
        base = None
    kwargs = {}
    for name, f in fields.items():
        sub_base = getattr(base, name) if base is not None else None
        if name in value:
            kwargs[name] = _build(hints[name], value[name], source, _join(path, name), sub_base)
        elif base is not None:
            kwargs[name] = sub_base
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise RecipeError(
                f"{source}: {_join(path, name)}: missing required key ({_type_name(hints[name])})"
            )
    try:
        return cls(**kwargs)
    except ValueError as e:
        # Top-level sections' errors already name the field, which is also the key.
        raise RecipeError(f"{source}: {path + ': ' if path else ''}{e}") from None


def _check(tp: Any, value: Any, path: str, source: str) -> Any:
    """Check `value` against a Literal type (bools never match ints, or the reverse)."""
    choices = typing.get_args(tp)
    if any(value == c and type(value) is type(c) for c in choices):
        return value
    hint = (
        _suggest(value, [c for c in choices if isinstance(c, str)])
        if isinstance(value, str)
        else ""
    )
    raise RecipeError(
        f"{source}: {path}: {_show(value)} is not one of {', '.join(map(repr, choices))}{hint}"
    )


def _unknown_key(source: str, path: str, key: Any, value: Any, valid: list[str]) -> RecipeError:
    where = f" under {path}" if path else ""
    return RecipeError(
        f"{source}: {_join(path, str(key))}: unknown key (value {_show(value)})"
        f"{_suggest(str(key), valid)}; valid keys{where}: {', '.join(valid)}"
    )


def _type_error(source: str, path: str, value: Any, tp: Any) -> RecipeError:
    hint = " (quote it to make it a string)" if tp is str and value is not None else ""
    return RecipeError(
        f"{source}: {path or '<top>'}: expected {_type_name(tp)}, "
        f"got {type(value).__name__} {_show(value)}{hint}"
    )


def _type_name(tp: Any) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        return f"a section of keys ({tp.__name__})"
    if origin is Literal:
        return "one of " + ", ".join(map(repr, args))
    if origin in (typing.Union, types.UnionType):
        return " or ".join("null" if a is type(None) else _type_name(a) for a in args)
    if origin in (list, tuple, dict):
        inner = ", ".join("..." if a is Ellipsis else _type_name(a) for a in args)
        return f"{origin.__name__}[{inner}]"
    return getattr(tp, "__name__", repr(tp))


def _suggest(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _show(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


# --- dumping ---------------------------------------------------------------------------------


def to_plain(obj: Any) -> Any:
    """Dataclasses, tuples and paths as plain dicts, lists and strings (what YAML can hold)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
    if isinstance(obj, list | tuple):
        return [to_plain(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_plain(v) for k, v in obj.items()}
    if isinstance(obj, Path):
        return str(obj)
    return obj


def recipe_to_dict(recipe: Recipe[Any]) -> dict[str, Any]:
    """The recipe as the mapping a recipe file holds: common keys, then the job's sections."""
    plain = to_plain(recipe)
    plain.pop("source")
    return {**{k: plain[k] for k in COMMON_KEYS}, **plain["config"]}


def dump_recipe(recipe: Recipe[Any]) -> str:
    """The fully resolved recipe as YAML; `load_recipe` of it gives an equal recipe."""
    return yaml.safe_dump(recipe_to_dict(recipe), sort_keys=False, default_flow_style=None)
