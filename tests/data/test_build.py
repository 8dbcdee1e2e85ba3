"""The real end-to-end build (tiny: three houses, real maps): files, card, reading back,
determinism, node paths, ground truth, the commands and the job."""

import gzip
import json
from dataclasses import replace

import cv2
import networkx as nx
import numpy as np
import pytest

from topovln.cli import main
from topovln.data.build import build_dataset
from topovln.data.episode import episode_to_vlnce
from topovln.data.files import (
    SPLITS,
    episodes_file,
    ground_truth_file,
    load_ground_truth,
    load_scene,
    load_split,
    load_vocab,
)
from topovln.language.vocab import UNK_INDEX, Vocab
from topovln.recipes import Recipe, TrackingConfig
from topovln.sim.kinematics import AgentState, step_agent
from topovln.world import NavGrid, scene_id
from topovln.world.navgrid import FIELD_MARGIN, FIELD_SLACK


def all_episodes(out):
    return {s: load_split(out, s) for s in SPLITS}


def test_layout_and_card(tiny):
    config, out, card = tiny
    eps = all_episodes(out)
    for split in SPLITS:
        assert episodes_file(out, split).is_file() and ground_truth_file(out, split).is_file()
        assert card["episodes"][split] == len(eps[split]) == config.paths(split) * 3
        s = card["splits"][split]
        assert s["paths"] == config.paths(split)
        assert s["instruction_words"]["mean"] == pytest.approx(
            np.mean([len(e.instruction_text.split()) for e in eps[split]]), abs=1e-3
        )
        for kind in ("ag", "predefined"):
            discarded = sum(e.node_paths[kind] is None for e in eps[split])
            assert card["discard_rates"][kind][split] == pytest.approx(discarded / len(eps[split]))
    assert card["vocab_size"] == len(load_vocab(out))
    assert card["r2r_mean_instruction_words"] == 29.0
    assert card["seed"] == 3 and card["timing"]["build_s"] > 0
    assert 3.0 <= card["splits"]["train"]["geodesic_m"]["min"]
    assert card["splits"]["train"]["rooms_per_path"]["min"] >= 2


def test_grounding_checked_on_every_episode(tiny):
    _, _, card = tiny
    g = card["grounding"]
    assert g["checked"] == sum(card["episodes"].values())
    assert g["pass_rate"] == 1.0, g["failures"]


def test_scenes_resolve_and_unseen_houses_are_unseen(tiny):
    config, out, _ = tiny
    eps = all_episodes(out)
    scenes = {s: {e.scene_id for e in eps[s]} for s in SPLITS}
    assert scenes["val_seen"] == scenes["train"]
    assert not scenes["train"] & scenes["val_unseen"] and not scenes["train"] & scenes["test"]
    for split, ids in scenes.items():
        assert ids == {scene_id(s) for s in config.house_seeds(split)}
        for sid in ids:
            assert scene_id(load_scene(out, sid).seed) == sid


def test_reading_back_gives_the_stored_episodes(tiny):
    _, out, _ = tiny
    for split in SPLITS:
        raw = json.loads(gzip.decompress(episodes_file(out, split).read_bytes()))["episodes"]
        assert [episode_to_vlnce(e) for e in load_split(out, split)] == raw


def test_ids_trajectories_and_vocabulary(tiny):
    config, out, _ = tiny
    eps = all_episodes(out)
    flat = [e for s in SPLITS for e in eps[s]]
    assert [e.episode_id for e in flat] == list(range(1, len(flat) + 1))
    by_traj = {}
    for e in flat:
        by_traj.setdefault(e.trajectory_id, []).append(e)
    for group in by_traj.values():
        assert len(group) == 3 and len({e.instruction_text for e in group}) == 3
        assert len({(e.start_position, e.reference_path, e.start_heading) for e in group}) == 1
    vocab = load_vocab(out)
    assert vocab == Vocab.build(e.instruction_text for e in eps["train"])
    assert all(load_vocab(out, s) == vocab for s in SPLITS)
    for e in flat:
        assert len(e.instruction_tokens) == config.max_tokens
        assert vocab.decode(e.instruction_tokens).split() == [
            w if w in vocab.stoi else "<unk>"
            for w in vocab.decode(vocab.encode(e.instruction_text)).split()
        ]
    assert all(UNK_INDEX not in e.instruction_tokens for e in eps["train"])


def test_ground_truth_replays_to_the_goal(tiny):
    config, out, _ = tiny
    for split in SPLITS:
        truth = load_ground_truth(out, split)
        for e in load_split(out, split):
            grid = NavGrid.from_house(load_scene(out, e.scene_id))
            gt = truth[e.episode_id]
            state = AgentState(*e.start_position, e.start_heading)
            for loc, action in zip(gt.locations, gt.actions, strict=True):
                assert np.allclose(loc, state.position, atol=1e-4)
                state, _ = step_agent(state, action, grid)
            assert np.linalg.norm(state.position - e.goal_position) <= e.goal_radius


def test_node_paths_are_map_paths(tiny, tiny_maps):
    # The first and last nodes are the geodesically closest to start and goal (within the
    # distance field's slack), at most 2 m away on foot.
    config, out, _ = tiny
    for split in SPLITS:
        for e in load_split(out, split):
            grid = NavGrid.from_house(load_scene(out, e.scene_id))
            for kind, topo in tiny_maps[e.scene_id].items():
                nodes = e.node_path(kind)
                d_start, d_goal = (
                    np.array([grid.geodesic_distance(p, np.asarray(q)) for p in topo.positions])
                    for q in (e.start_position, e.goal_position)
                )
                g = topo.graph()
                if nodes is None:  # too far, or the closest nodes along the path are apart
                    assert (
                        d_start.min() > 2.0 - FIELD_MARGIN
                        or d_goal.min() > 2.0 - FIELD_MARGIN
                        or nx.number_connected_components(g) > 1
                    )
                    continue
                for d, n in ((d_start, nodes[0]), (d_goal, nodes[-1])):
                    assert d[n] <= FIELD_SLACK * d.min() + FIELD_MARGIN
                    assert d[n] <= FIELD_SLACK * 2.0 + FIELD_MARGIN
                assert len(set(nodes)) == len(nodes)
                assert all(g.has_edge(a, b) for a, b in zip(nodes[:-1], nodes[1:], strict=True))


def test_same_seed_same_bytes_other_seed_other_episodes(tiny, tmp_path):
    # Built again in two processes: the same files, byte for byte.
    config, out, card = tiny
    again = build_dataset(config, tmp_path / "again", seed=3, workers=2)
    assert again["timing"]["maps_built"] == 0  # maps came from the cache
    files = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    assert files == sorted(
        p.relative_to(tmp_path / "again") for p in (tmp_path / "again").rglob("*") if p.is_file()
    )
    for rel in files:
        if rel.name != "card.json":
            assert (out / rel).read_bytes() == (tmp_path / "again" / rel).read_bytes(), rel
    assert {**card, "timing": None} == {**again, "timing": None}
    assert again["timing"]["workers"] == 2
    other = build_dataset(config, tmp_path / "other", seed=4)
    assert other["timing"]["maps_built"] == 0
    assert load_split(tmp_path / "other", "train")[0] != load_split(out, "train")[0]


def test_more_train_paths_keep_the_first_ones_and_every_other_split(tiny, tmp_path):
    # How recipes/dataset_r2r_61x3.yaml relates to dataset_r2r.yaml: a house draws its paths one
    # after another from its own stream, so three times the paths start with the same ones.
    config, out, _ = tiny
    build_dataset(replace(config, train_paths=3 * config.train_paths), tmp_path / "more", seed=3)

    def drawn(root, split):
        return [(e.scene_id, e.reference_path, e.instruction_text) for e in load_split(root, split)]

    assert len(drawn(tmp_path / "more", "train")) == 3 * len(drawn(out, "train"))
    assert set(drawn(out, "train")) <= set(drawn(tmp_path / "more", "train"))
    for split in ("val_seen", "val_unseen", "test"):
        assert drawn(tmp_path / "more", split) == drawn(out, split)


def test_refuses_a_folder_that_is_not_a_dataset(tiny, tmp_path):
    config, _, _ = tiny
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="holds no card.json; refusing"):
        build_dataset(config, tmp_path)


def test_stats_and_show_commands(tiny, tmp_path, capsys):
    _, out, card = tiny
    assert main(["data", "stats", str(out)]) == 0
    assert json.loads(capsys.readouterr().out) == card
    ep = load_split(out, "val_unseen")[0]
    png = tmp_path / "ep.png"
    assert main(["data", "show", str(ep.episode_id), "--data", str(out), "--out", str(png)]) == 0
    img = cv2.imread(str(png))
    assert img is not None and img.shape[0] > 300
    reference = np.all(img == (200, 90, 20), axis=-1)  # the reference path's colour
    assert reference.sum() > 50
    assert main(["data", "show", "99999", "--data", str(out)]) == 2
    assert "no episode with id 99999" in capsys.readouterr().err


def test_dataset_job(tiny, tmp_path):
    from topovln.jobs.dataset import DatasetJobConfig
    from topovln.tracking import run_recipe

    config, _, card = tiny
    recipe = Recipe(
        job="dataset",
        name="dataset-test",
        config=DatasetJobConfig(out=str(tmp_path / "data"), dataset=config),
        seed=3,
        tracking=TrackingConfig(backends=["csv"]),
        runs_dir=str(tmp_path / "runs"),
    )
    run_dir, summary = run_recipe(recipe)
    assert summary["data/episodes/train"] == card["episodes"]["train"]
    assert summary["data/grounding_pass_rate"] == card["grounding"]["pass_rate"]
    assert json.loads((run_dir / "card.json").read_text())["episodes"] == card["episodes"]
    assert len(list((run_dir / "images").glob("data/episode_*.png"))) == len(SPLITS)
    assert (run_dir / "csv").is_dir()
