"""The real CLI and the quickstart pipeline, end to end (tiny sizes)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from topovln.cli import main

REPO = Path(__file__).resolve().parents[1]
TOPOVLN = Path(sys.executable).with_name("topovln")


def _cli(*args, cwd=REPO):
    return subprocess.run(
        [str(TOPOVLN), *args], cwd=cwd, capture_output=True, text=True, timeout=600
    )


def test_quickstart_pipeline_end_to_end(tmp_path):
    maps_recipe = tmp_path / "maps.yaml"
    maps_recipe.write_text(
        "job: maps\nname: maps\nscene_seeds: [4]\n"
        f"cache_dir: {tmp_path / 'cache'}\n"
        "sim: {pano: {height: 16, width: 48}}\n"
        "maps: {exploration: {n_trajectories: 3, waypoints_per_trajectory: 3}}\n"
    )
    proc = _cli(
        "run",
        "recipes/quickstart.yaml",
        f"runs_dir={tmp_path / 'runs'}",
        "tracking.backends=[csv]",
        "scene_seeds=[4]",
        "picture_points=1",
        "env.sim.pano.height=16",
        "env.sim.pano.width=48",
        "rollouts.pool.scene_seeds=[4]",
        "rollouts.frames=40",
        "rollouts.frames_per_batch=20",
        f"stages=[{{recipe: {maps_recipe}}}]",
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    (run_dir,) = (tmp_path / "runs").iterdir()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["rollouts_frames"] == 20  # the first batch (start-up) is not timed
    assert summary["rollouts_frames_per_s"] > 0
    assert summary["maps_ag_components_mean"] == 1
    assert (run_dir / "recipe.yaml").exists()
    assert (run_dir / "houses" / "house-0004.json").exists()
    assert (run_dir / "pictures" / "house-0004" / "plan.png").exists()
    assert list((run_dir / "0-maps" / "images").rglob("*.png"))
    assert (run_dir / "0-maps" / "stats.md").read_text().startswith("| map |")
    assert (run_dir / "csv" / "scalars").is_dir()


@pytest.mark.parametrize(
    "args, message",
    [
        (["render", "--scene-seed", "-1", "--out", "x"], "--scene-seed -1: seeds are >= 0"),
        (["maps", "stats", "--scene-seed", "-3"], "--scene-seed -3: seeds are >= 0"),
        (["run", "recipes/quickstart.yaml", "rollouts.framez=3"], "rollouts.framez"),
        (["run", "recipes/quickstart.yaml", "picture_points=two"], "picture_points"),
        (["run", "recipes/quickstart.yaml", "scene_seeds=[-1]"], "scene_seeds"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("topovln: error:") and message in err[0], err


def test_corrupted_house_json(tmp_path, capsys):
    bad = tmp_path / "house.json"
    bad.write_text('{"seed": 3, "rooms": [')
    assert main(["render", "--house", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and "JSON" in err[0], err
    bad.write_text(json.dumps({"seed": 3}))
    assert main(["render", "--house", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert str(bad) in err and "missing" in err and "field config" in err


def test_render_writes_pictures(tmp_path):
    proc = _cli("render", "--scene-seed", "3", "--out", str(tmp_path), "--points", "1")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "plan.png").stat().st_size > 1000
    assert (tmp_path / "pano_0.png").stat().st_size > 500
