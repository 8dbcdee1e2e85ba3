"""Bring your own episodes: a VLN-CE file naming mesh scenes (the tiny build's val_unseen house
exported to .glb, ``mp3d/<scan>/<scan>.glb`` style, start headings off the 15-degree sectors)
imported as a dataset folder and run through vln_eval with the oracle agent."""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path

import pytest
import yaml

from topovln.cli import main
from topovln.data.files import episodes_file, load_card, load_scene, load_split
from topovln.sim.export import export_house


def _vlnce_file(tiny_data: Path, scenes: Path, out: Path) -> list[dict]:
    """The tiny val_unseen episodes naming exported meshes, headings turned by 5 degrees."""
    doc = json.loads(gzip.decompress(episodes_file(tiny_data, "val_unseen").read_bytes()))
    for sid in {d["scene_id"] for d in doc["episodes"]}:
        export_house(load_scene(tiny_data, sid), scenes / "mp3d" / sid / f"{sid}.glb")
    for d in doc["episodes"]:
        d["scene_id"] = f"mp3d/{d['scene_id']}/{d['scene_id']}.glb"
        x, y, z, w = d["start_rotation"]
        half = math.atan2(y, w) + math.radians(5) / 2  # 5 degrees more about +y
        d["start_rotation"] = [0.0, math.sin(half), 0.0, math.cos(half)]
        d["info"].pop("node_paths", None)  # a plain VLN-CE file has none
    out.write_bytes(gzip.compress(json.dumps(doc).encode()))
    return doc["episodes"]


@pytest.fixture(scope="module")
def imported(tiny, tmp_path_factory):
    config, data, _ = tiny
    root = tmp_path_factory.mktemp("import")
    source = _vlnce_file(data, root / "scenes", root / "val_unseen.json.gz")
    argv = ["data", "import", "--episodes", str(root / "val_unseen.json.gz")]
    argv += ["--split", "val_unseen", "--scenes-dir", str(root / "scenes")]
    argv += ["--out", str(root / "mesh"), "--like", str(data), "--maps-cache", str(root / "maps")]
    assert main(argv) == 0
    return root, source


def test_import_writes_a_dataset_of_mesh_scenes(imported, tiny):
    root, source = imported
    card = load_card(root / "mesh")
    assert card["import"]["episodes_kept"] == len(source) == card["episodes"]["val_unseen"]
    assert card["import"]["rounded_headings"] == len(source)
    assert card["import"]["mean_rounding_deg"] == pytest.approx(5.0, abs=1e-3)
    assert card["config"]["maps"]["kinds"] == ["ag"]  # meshes carry no room labels
    original = {ep.episode_id: ep for ep in load_split(tiny[1], "val_unseen")}
    for ep in load_split(root / "mesh", "val_unseen"):
        assert ep.scene_id.startswith("mp3d/") and ep.scene_id.endswith(".glb")
        assert ep.start_heading == pytest.approx(original[ep.episode_id].start_heading)
        assert ep.node_paths["ag"] is not None


@pytest.mark.slow  # about 2 minutes on 2 busy cores: SAPIEN workers start and render the episodes
def test_vln_eval_runs_on_the_mesh_episodes(imported, tmp_path):
    root, source = imported
    recipe = {
        "job": "vln_eval",
        "name": "vln_eval_mesh",
        "seed": 0,
        "tracking": {"backends": ["csv"]},
        "runs_dir": str(tmp_path / "runs"),
        "dataset": str(root / "mesh"),
        "maps_cache": str(root / "maps"),
        "agents": [{"planner": {"name": "shortest_path"}, "controller": {"name": "expert"}}],
        "kinds": ["ag"],
        "splits": ["val_unseen"],
        "workers": 1,
        "pictures": 1,
        "videos": 0,
        "bootstrap_resamples": 20,
    }
    path = tmp_path / "vln_eval.yaml"
    path.write_text(yaml.safe_dump(recipe))
    assert main(["run", str(path)]) == 0
    (run,) = (tmp_path / "runs").iterdir()
    (row,) = json.loads((run / "results.json").read_text())
    assert row["episodes"] == len(source) and row["sr"] >= 0.95  # the oracle reaches every goal


def test_bad_episode_file_and_off_floor_start(imported, tmp_path, capsys):
    root, source = imported
    base = ["data", "import", "--split", "val_unseen", "--scenes-dir", str(root / "scenes")]
    assert (
        main([*base, "--episodes", str(tmp_path / "none.json.gz"), "--out", str(tmp_path / "a")])
        == 2
    )
    assert "no such episode file" in capsys.readouterr().err
    doc = {"episodes": [dict(source[0], start_position=[-50.0, 0.0, 50.0])]}
    doc["instruction_vocab"] = json.loads(
        gzip.decompress(episodes_file(root / "mesh", "val_unseen").read_bytes())
    )["instruction_vocab"]
    bad = tmp_path / "off.json"
    bad.write_text(json.dumps(doc))
    argv = [*base, "--episodes", str(bad), "--out", str(tmp_path / "b")]
    assert main([*argv, "--maps-cache", str(root / "maps")]) == 2
    err = capsys.readouterr().err
    assert "start position (-50.00, -50.00) is off the navigable floor of mp3d/" in err
    assert len(err.strip().splitlines()) == 1
