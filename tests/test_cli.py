"""The `topovln` command: end-to-end `run` with a tiny job, `recipes`, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import yaml

from topovln.cli import main
from topovln.recipes import Recipe, register_job

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class CountConfig:
    """Tiny job config: how many steps to log."""

    steps: int = 3

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise ValueError(f"steps must be >= 1, got {self.steps}")


@register_job("count_cli", config=CountConfig)
def count_job(recipe: Recipe[CountConfig], run) -> dict:
    rng = np.random.default_rng(recipe.seed)
    values = rng.random(recipe.config.steps)
    for step, value in enumerate(values):
        run.log_scalars({"train/value": value}, step=step)
    return {"mean": float(values.mean()), "steps": recipe.config.steps}


@register_job("broken_cli", config=CountConfig)
def broken_job(recipe: Recipe[CountConfig], run) -> dict:
    raise RuntimeError("simulated bug")


def recipe_file(tmp_path: Path, job: str = "count_cli", extra: str = "") -> Path:
    path = tmp_path / "count.yaml"
    path.write_text(
        f"# Counts a few random numbers.\njob: {job}\nname: count\nseed: 4\n"
        f"runs_dir: {tmp_path / 'runs'}\ntracking: {{backends: [csv]}}\n{extra}"
    )
    return path


def test_run_end_to_end(tmp_path, capsys):
    assert main(["run", str(recipe_file(tmp_path)), "steps=5"]) == 0
    out = capsys.readouterr().out.strip()
    (run_dir,) = (tmp_path / "runs").iterdir()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert out == f"{run_dir}: mean={summary['mean']:.4g} steps=5"
    expected = np.random.default_rng(4).random(5)
    assert summary["mean"] == float(expected.mean())
    assert summary["host/torch"] == torch.__version__ and summary["host/cpu_capability"]
    saved = yaml.safe_load((run_dir / "recipe.yaml").read_text())
    assert saved["job"] == "count_cli" and saved["steps"] == 5 and saved["seed"] == 4
    lines = (run_dir / "csv" / "scalars" / "train" / "value.csv").read_text().splitlines()
    assert len(lines) == 5 and lines[0] == f"0,{expected[0]}"


def test_unknown_key_is_one_stderr_line_with_exit_2(tmp_path, capsys):
    assert main(["run", str(recipe_file(tmp_path, extra="stpes: 2\n"))]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"topovln: error: {tmp_path / 'count.yaml'}: stpes: unknown key")
    assert "did you mean 'steps'?" in err
    assert not (tmp_path / "runs").exists()


def test_value_error_from_config_and_missing_file(tmp_path, capsys):
    assert main(["run", str(recipe_file(tmp_path)), "steps=0"]) == 2
    assert "steps must be >= 1, got 0" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "nope.yaml")]) == 2
    err = capsys.readouterr().err
    assert err == f"topovln: error: no such file or directory: {tmp_path / 'nope.yaml'}\n"


def test_unexpected_error_hint_and_debug_traceback(tmp_path, capsys, monkeypatch):
    path = recipe_file(tmp_path, job="broken_cli")
    monkeypatch.delenv("TOPOVLN_DEBUG", raising=False)
    assert main(["run", str(path)]) == 1
    err = capsys.readouterr().err
    assert err == (
        "topovln: error: RuntimeError: simulated bug (set TOPOVLN_DEBUG=1 to see the traceback)\n"
    )
    monkeypatch.setenv("TOPOVLN_DEBUG", "1")
    assert main(["run", str(path)]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and 'raise RuntimeError("simulated' in err
    assert err.endswith("topovln: error: RuntimeError: simulated bug\n")


def test_recipes_lists_files_with_jobs(tmp_path, capsys):
    recipe_file(tmp_path)
    (tmp_path / "bad.yaml").write_text("job: [\n")
    assert main(["recipes", "--dir", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == [str(tmp_path / "bad.yaml"), "(invalid", "YAML)"]
    assert lines[1].split(None, 2) == [
        str(tmp_path / "count.yaml"),
        "count_cli",
        "Counts a few random numbers.",
    ]


def test_run_finds_a_recipe_by_name_in_recipes(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "recipes").mkdir()
    recipe_file(tmp_path).rename(tmp_path / "recipes" / "count.yaml")
    assert main(["run", "count", "steps=1"]) == 0
    assert "steps=1" in capsys.readouterr().out


def test_installed_command_prints_no_traceback(tmp_path):
    path = tmp_path / "r.yaml"
    path.write_text("job: no_such_job\nname: x\n")
    exe = Path(sys.executable).with_name("topovln")
    result = subprocess.run([exe, "run", str(path)], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 2
    assert result.stderr.startswith(f"topovln: error: {path}: job: unknown job 'no_such_job'")
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
