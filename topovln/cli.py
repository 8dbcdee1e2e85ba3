"""The `topovln` command.

    topovln run RECIPE [key=value ...]   run a recipe (see topovln.recipes)
    topovln recipes                      list the recipes in recipes/ and their jobs

Adding a subcommand: write, in any module, a function `add(parser: argparse.ArgumentParser)`
that adds the command's arguments and sets `parser.set_defaults(handler=fn)`, where
`fn(args: argparse.Namespace) -> int | None` runs it; then add one line to COMMANDS:

    "bench": ("topovln.bench.cli:add", "time environment steps and renders"),

Only the module of the command being run is imported, so `topovln --help` stays fast and never
loads SAPIEN; keep heavy imports inside the handler anyway. A handler reports user errors by
raising TopovlnError or ValueError (printed as one `topovln: error: ...` line, exit code 2).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from topovln import __version__
from topovln.errors import TopovlnError

# Subcommand name -> ("module:function" that adds its arguments, one-line help).
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("topovln.cli:add_run", "run a recipe: topovln run RECIPE [key=value ...]"),
    "recipes": ("topovln.cli:add_recipes", "list the recipes in recipes/ with their jobs"),
    "bench": ("topovln.bench.cli:add", "benchmarks printing JSON: topovln bench env|maps|..."),
    "render": ("topovln.commands.render:add", "scene plan and RGB-D panoramas as PNG files"),
    "maps": ("topovln.commands.maps:add", "topological maps of a scene: build | stats | show"),
    "scene": ("topovln.commands.scene:add", "scenes as mesh files: export | info"),
    "data": ("topovln.commands.data:add", "VLN-CE episode datasets: build | stats | show"),
    "navigate": ("topovln.commands.navigate:add", "run and picture one episode of a VLN agent"),
    "compare": (
        "topovln.commands.compare:add",
        "two evaluations (or models / agents of one) of the same episodes, paired (JSON)",
    ),
    "launch": (
        "topovln.commands.launch:add",
        "a recipe as a Slurm (or local) submitit job, requeued and resumed on preemption",
    ),
}

RECIPES_DIR = Path("recipes")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `topovln` command; returns the exit status.

    Example:
        >>> main(["run", "recipes/quickstart.yaml", "seed=1"])  # doctest: +SKIP
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = os.environ.get("TOPOVLN_DEBUG", "") not in ("", "0")
    try:
        args = _parser(argv).parse_args(argv)
        return int(args.handler(args) or 0)
    except KeyboardInterrupt:
        if debug:
            traceback.print_exc()
        print("topovln: interrupted", file=sys.stderr)
        return 130
    except (TopovlnError, ValueError, FileNotFoundError) as e:
        if debug:
            traceback.print_exc()
        print(f"topovln: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except Exception as e:
        if debug:
            traceback.print_exc()
        hint = "" if debug else " (set TOPOVLN_DEBUG=1 to see the traceback)"
        print(f"topovln: error: {type(e).__name__}: {_one_line(e)}{hint}", file=sys.stderr)
        return 1


def _parser(argv: list[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="topovln", description="Topological vision-and-language navigation on TorchRL."
    )
    parser.add_argument("--version", action="version", version=f"topovln {__version__}")
    sub = parser.add_subparsers(title="commands", metavar="COMMAND", required=True)
    chosen = argv[0] if argv else None
    for name, (target, help) in COMMANDS.items():
        command = sub.add_parser(name, help=help, description=help)
        if name == chosen:
            module, _, func = target.partition(":")
            getattr(importlib.import_module(module), func)(command)
    return parser


def _one_line(error: BaseException) -> str:
    if isinstance(error, FileNotFoundError) and error.filename is not None:
        return f"no such file or directory: {error.filename}"
    return " ".join(str(error).split()) or type(error).__name__


# --- topovln run -----------------------------------------------------------------------------


def add_run(parser: argparse.ArgumentParser) -> None:
    """Arguments of `topovln run`."""
    parser.add_argument("recipe", help="recipe file, or the name of one in recipes/")
    parser.add_argument(
        "overrides", nargs="*", metavar="key=value", help="override recipe keys, e.g. seed=3"
    )
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> None:
    from topovln.recipes import load_recipe

    recipe = load_recipe(_recipe_path(args.recipe), args.overrides)
    from topovln.tracking import run_recipe  # imports torch: only once the recipe is valid

    run_dir, summary = run_recipe(recipe)
    from topovln.distributed import is_main

    if not is_main():
        return  # under torchrun, rank 0 reports
    metrics = " ".join(f"{k}={_fmt(v)}" for k, v in summary.items() if _is_scalar(v))
    print(f"{run_dir}: {metrics}" if metrics else str(run_dir))


def _recipe_path(arg: str) -> Path:
    path = Path(arg)
    named = RECIPES_DIR / f"{arg}.yaml"
    if not path.exists() and path.suffix == "" and named.exists():
        return named
    return path


def _is_scalar(value: object) -> bool:
    return isinstance(value, int | float | str | bool)


def _fmt(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


# --- topovln recipes -------------------------------------------------------------------------


def add_recipes(parser: argparse.ArgumentParser) -> None:
    """Arguments of `topovln recipes`."""
    parser.add_argument(
        "--dir", type=Path, default=RECIPES_DIR, help="folder to list (default: recipes/)"
    )
    parser.set_defaults(handler=_recipes)


def _recipes(args: argparse.Namespace) -> None:
    from topovln.recipes import read_yaml

    if not args.dir.is_dir():
        raise FileNotFoundError(2, "no such directory", str(args.dir))
    files = sorted(args.dir.glob("*.yaml"))
    if not files:
        print(f"no recipes in {args.dir}")
    width = max((len(str(f)) for f in files), default=0)
    for path in files:
        text = path.read_text(encoding="utf-8")
        try:
            data = read_yaml(text, str(path))
            job = data.get("job", "?") if isinstance(data, dict) else "?"
        except TopovlnError:
            job = "(invalid YAML)"
        print(f"{str(path):<{width}}  {job!s:<18} {_first_comment(text)}".rstrip())


def _first_comment(text: str) -> str:
    """The first `# ...` line of a recipe: its one-line description."""
    for line in text.splitlines():
        if line.startswith("#"):
            return line.lstrip("#").strip()
    return ""
