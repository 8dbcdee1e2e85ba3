"""Planner evaluation in isolation on a synthetic dataset: results.json rows, intervals,
CMTP-NS's missing SR / NE, the table, attention, the planner_eval job and the recipes."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from topovln.evaluate.planner import PlannerEvalConfig, PlannerModelEntry, evaluate_planners
from topovln.jobs.planner import open_dataset
from topovln.modules.planner import PlannerConfig
from topovln.modules.planner.checkpoint import read_planner_checkpoint, save_planner_checkpoint
from topovln.recipes import load_recipe, recipe_from_dict
from topovln.tracking import run_recipe
from topovln.train.planner import train_planner
from topovln.train.planner_data import load_planner_data
from topovln.viz.attention import attention_figure

MODELS = {"GNN": "gnn", "CMTP": "cmtp", "CMTP-NS": "cmtp_ns"}
RECIPES = Path(__file__).resolve().parents[2] / "recipes"


def train_tiny(root: Path, base, source, name: str, variant: str, **extra) -> Path:
    """A tiny planner trained on the synthetic dataset (the base recipe's epochs), exported to
    root / f"{name}.pt"."""
    planner = PlannerConfig.preset(
        "cpu",
        variant=variant,
        d_model=32,
        gnn_out_dim=32,
        gnn_node_dim=32,
        gnn_hidden=32,
        d_ff=64,
        n_heads=2,
        lang_layers=1,
        map_layers=1,
        cross_layers=1,
        max_steps=10,
        **extra,
    )
    torch.manual_seed(0)
    export = root / f"{name}.pt"
    train_planner(
        replace(base, planner=planner, export=str(export)), source, root / f"run-{name}", seed=0
    )
    return export


@pytest.fixture(scope="module")
def trained(synthetic_planner_dataset, planner_train_config):
    """A synthetic dataset and three tiny models trained on it for two epochs."""
    root = synthetic_planner_dataset("planner-eval", seed=1)
    base = planner_train_config(root)
    source = open_dataset(base.dataset, base.maps_cache)
    for name, variant in MODELS.items():
        train_tiny(root, base, source, name, variant)
    return root, source


def eval_config(root: Path, **overrides) -> PlannerEvalConfig:
    models = tuple(PlannerModelEntry(name, str(root / f"{name}.pt")) for name in MODELS)
    base = dict(
        dataset=str(root / "data"),
        maps_cache=str(root / "maps"),
        models=models,
        bootstrap_resamples=200,
        attention_episodes=2,
    )
    return PlannerEvalConfig(**{**base, **overrides})


@pytest.fixture(scope="module")
def evaluated(trained, tmp_path_factory):
    root, source = trained
    out = tmp_path_factory.mktemp("evaluated")
    return out, evaluate_planners(eval_config(root), source, out, seed=0)


def test_rows_intervals_and_the_no_stop_ablation(trained, evaluated):
    _, source = trained
    tmp_path, result = evaluated
    rows = json.loads((tmp_path / "results.json").read_text())
    assert rows == json.loads(json.dumps(result.rows))
    assert len(rows) == 3 * 2 * 2
    assert {(r["model"], r["map"], r["split"]) for r in rows} == {
        (m, k, s) for m in MODELS for k in ("ag", "predefined") for s in ("val_seen", "val_unseen")
    }
    counts = {
        (k, s): sum(ep.node_path(k) is not None for ep in source.episodes(s))
        for k in ("ag", "predefined")
        for s in ("val_seen", "val_unseen")
    }
    for r in rows:
        assert r["episodes"] == counts[(r["map"], r["split"])]
        assert r["os_ci"][0] <= r["os"] <= r["os_ci"][1]
        if r["model"] == "CMTP-NS":
            assert r["sr"] is None and r["ne"] is None and r["sr_ci"] is None
        else:
            assert 0 <= r["sr"] <= r["os"] <= 1 and r["ne"] >= 0
            assert r["sr_ci"][0] <= r["sr"] <= r["sr_ci"][1]
            assert r["ne_ci"][0] <= r["ne"] <= r["ne_ci"][1]
    plans = json.loads((tmp_path / "plans.json").read_text())
    ns = plans["CMTP-NS"]["ag"]["val_seen"]
    assert all(len(p) == 11 for p in ns.values())  # never stops: start + max_steps nodes
    for r in rows:  # off-edge plans, counted again from the plans and the maps' edges
        by_episode = {str(ep.episode_id): ep.scene_id for ep in source.episodes(r["split"])}
        plans_of = plans[r["model"]][r["map"]][r["split"]]
        crossing = 0
        for episode_id, plan in plans_of.items():
            edges = {tuple(e) for e in source.maps(by_episode[episode_id])[r["map"]].edges.tolist()}
            crossing += any(
                a != b and (a, b) not in edges for a, b in zip(plan[:-1], plan[1:], strict=True)
            )
        assert r["off_edge_plans"] == crossing / len(plans_of)
        assert r["off_edge_plans_ci"][0] <= r["off_edge_plans"] <= r["off_edge_plans_ci"][1]
        assert r["off_edge_hops"] >= crossing and r["hops"] == sum(
            len(p) - 1 for p in plans_of.values()
        )
        if r["model"] == "GNN":  # shortest paths follow edges
            assert r["off_edge_plans"] == 0
    table = (tmp_path / "table.md").read_text()
    assert "| AG | CMTP |" in table and "| Predefined | GNN |" in table
    assert "off-edge %" in table.splitlines()[0]
    assert "| AG | CMTP-NS | - |" in table


def test_episode_results_pair_two_models(evaluated):
    """episode_results.json averages to results.json's rows, and `topovln compare` pairs two
    models of the run, with the node index where the plans of the episodes one model alone
    succeeded on part (checked against plans.json); a never-stopping model has no SR to pair."""
    from topovln.cli import main
    from topovln.evaluate.compare import compare_runs

    out, result = evaluated
    episodes = json.loads((out / "episode_results.json").read_text())
    for r in result.rows:
        cell = (r["model"], r["map"], r["split"])
        mine = [e for e in episodes if (e["model"], e["map"], e["split"]) == cell]
        assert len(mine) == r["episodes"]
        assert sum(e["off_edge_hops"] for e in mine) == r["off_edge_hops"]
        for name in ("sr", "os", "ne"):
            if r[name] is None:
                assert {e[name] for e in mine} == {None}
            else:
                assert np.mean([e[name] for e in mine]) == pytest.approx(r[name])
    compared = compare_runs(out, out, "CMTP", "GNN")
    assert (compared["model_a"], compared["model_b"]) == ("CMTP", "GNN")
    sr = {(r["model"], r["map"], r["split"]): r["sr"] for r in result.rows}
    for cell in compared["cells"]:
        key = (cell["map"], cell["split"])
        assert cell["success_a"] == pytest.approx(sr[("CMTP", *key)])
        assert cell["success_b"] == pytest.approx(sr[("GNN", *key)])
    assert compared["total"]["episodes"] == sum(c["episodes"] for c in compared["cells"])
    plans = json.loads((out / "plans.json").read_text())
    sr = {(e["model"], e["map"], e["split"], e["episode_id"]): e["sr"] for e in episodes}
    for cell in compared["cells"]:
        for side, winner, loser in (("only_a", "CMTP", "GNN"), ("only_b", "GNN", "CMTP")):
            parts = cell["plans_part"][side]
            assert sum(parts.values()) == cell[side]
            expected: dict[str, int] = {}
            for episode_id, mine in plans["CMTP"][cell["map"]][cell["split"]].items():
                key = (cell["map"], cell["split"], int(episode_id))
                if sr[(winner, *key)] and not sr[(loser, *key)]:
                    theirs = plans["GNN"][cell["map"]][cell["split"]][episode_id]
                    i = 0
                    while i < min(len(mine), len(theirs)) and mine[i] == theirs[i]:
                        i += 1
                    expected[str(i)] = expected.get(str(i), 0) + 1
            assert parts == dict(sorted(expected.items(), key=lambda kv: int(kv[0])))
    assert any(c["plans_part"]["only_a"] or c["plans_part"]["only_b"] for c in compared["cells"])
    with pytest.raises(ValueError, match="model 'CMTP-NS' has no sr"):
        compare_runs(out, out, "CMTP", "CMTP-NS")
    assert main(["compare", str(out), "--agent-a", "CMTP", "--agent-b", "CMTP"]) == 0


def test_attention_rows_are_distributions_over_the_words(trained, evaluated, tmp_path):
    root, source = trained
    _, result = evaluated
    assert len(result.attention) == 2
    for ex in result.attention:
        assert ex.attention.shape == (len(ex.plan_xy), len(ex.words))
        np.testing.assert_allclose(ex.attention.sum(1), 1.0, rtol=1e-5)
        img = attention_figure(
            source.house(ex.scene_id),
            ex.plan_xy,
            ex.words,
            ex.attention,
            ex.goal,
            ex.reference,
            "t",
        )
        assert img.ndim == 3 and img.dtype == np.uint8 and (img < 250).mean() > 0.05
    with pytest.raises(ValueError, match="attention pictures need a cmtp variant"):
        evaluate_planners(eval_config(root, attention_model="GNN"), source, tmp_path / "x", 0)


def assert_hops_on_edges(plans: dict, source) -> None:
    """Every hop of the val_seen AG plans `plans` (episode id -> nodes) follows a map edge."""
    scenes = {str(ep.episode_id): ep.scene_id for ep in source.episodes("val_seen")}
    hops = 0
    for episode_id, plan in plans.items():
        edges = {tuple(e) for e in source.maps(scenes[episode_id])["ag"].edges.tolist()}
        for a, b in zip(plan[:-1], plan[1:], strict=True):
            assert (a, b) in edges, (episode_id, plan)
            hops += 1
    assert hops > 0


def test_neighbours_only_decoding_keeps_plans_on_the_map_edges(trained, tmp_path):
    root, source = trained
    # CMTP-NS never stops, so every plan has max_steps hops to check.
    entry = PlannerModelEntry("CMTP+nbr", str(root / "CMTP-NS.pt"), neighbours_only=True)
    cfg = eval_config(
        root, models=(entry,), kinds=("ag",), splits=("val_seen",), attention_model=None
    )
    result = evaluate_planners(cfg, source, tmp_path, seed=0)
    assert result.rows[0]["neighbours_only"] is True
    assert result.rows[0]["off_edge_plans"] == 0 and result.rows[0]["off_edge_hops"] == 0
    plans = json.loads((tmp_path / "plans.json").read_text())["CMTP+nbr"]["ag"]["val_seen"]
    assert_hops_on_edges(plans, source)


def test_connected_hops_follow_the_edges_to_the_same_ends(trained, tmp_path):
    root, source = trained
    entries = (
        PlannerModelEntry("CMTP-NS", str(root / "CMTP-NS.pt")),
        PlannerModelEntry("CMTP-NS+c", str(root / "CMTP-NS.pt"), connect_hops=True),
    )
    cfg = eval_config(
        root, models=entries, kinds=("ag",), splits=("val_seen",), attention_model=None
    )
    result = evaluate_planners(cfg, source, tmp_path, seed=0)
    assert [r["connect_hops"] for r in result.rows] == [False, True]
    assert result.rows[0]["off_edge_hops"] > 0  # something to connect
    assert result.rows[1]["off_edge_hops"] == 0
    plans = json.loads((tmp_path / "plans.json").read_text())
    connected = plans["CMTP-NS+c"]["ag"]["val_seen"]
    assert_hops_on_edges(connected, source)
    for episode_id, plan in plans["CMTP-NS"]["ag"]["val_seen"].items():
        mine = connected[episode_id]
        assert mine[0] == plan[0] and len(mine) >= min(len(plan), 2)


def test_goal_decoding_entries_plan_shortest_paths_to_the_goal_heads_node(
    trained, planner_train_config, tmp_path
):
    root, source = trained
    goal = train_tiny(
        tmp_path,
        planner_train_config(root, epochs=6),
        source,
        "CMTP-goal",
        "cmtp",
        goal_loss_weight=1.0,
    )
    entry = PlannerModelEntry("CMTP+goal", str(goal), goal_decoding=True)
    reranked = PlannerModelEntry("CMTP+goal5", str(goal), goal_decoding=True, goal_candidates=5)
    replanned = PlannerModelEntry("CMTP+replan", str(goal), goal_decoding=True, goal_replan=True)
    cfg = eval_config(
        root,
        models=(entry, reranked, replanned),
        kinds=("ag",),
        splits=("val_seen",),
        attention_model=None,
    )
    result = evaluate_planners(cfg, source, tmp_path, seed=0)
    assert [r["goal_candidates"] for r in result.rows] == [1, 5, 1]
    assert [r["goal_replan"] for r in result.rows] == [False, False, True]
    for row in result.rows:
        assert row["goal_decoding"] is True and row["off_edge_hops"] == 0
    for name in ("CMTP+goal", "CMTP+goal5", "CMTP+replan"):
        plans = json.loads((tmp_path / "plans.json").read_text())[name]["ag"]["val_seen"]
        assert_hops_on_edges(plans, source)
    with pytest.raises(ValueError, match="goal_decoding=True: .* goal_loss_weight > 0"):
        plain = PlannerModelEntry("CMTP", str(root / "CMTP.pt"), goal_decoding=True)
        evaluate_planners(replace(cfg, models=(plain,)), source, tmp_path / "bad", seed=0)


def test_beam_width_entries_decode_with_their_beam(trained, evaluated, tmp_path):
    root, source = trained
    _, greedy = evaluated
    entries = (
        PlannerModelEntry("CMTP-b1", str(root / "CMTP.pt"), beam_width=1),
        PlannerModelEntry("CMTP-b3", str(root / "CMTP.pt"), beam_width=3),
    )
    cfg = eval_config(root, models=entries, attention_model=None)
    result = evaluate_planners(cfg, source, tmp_path, seed=0)
    assert [r["beam_width"] for r in result.rows] == [1] * 4 + [3] * 4
    plans = json.loads((tmp_path / "plans.json").read_text())
    greedy_rows = [r for r in greedy.rows if r["model"] == "CMTP"]
    for mine, theirs in zip(result.rows[:4], greedy_rows, strict=True):
        assert mine["sr"] == theirs["sr"] and mine["os"] == theirs["os"]  # width 1 is greedy
    starts = {str(ep.episode_id): ep for ep in source.episodes("val_seen")}
    for episode_id, plan in plans["CMTP-b3"]["ag"]["val_seen"].items():
        assert plan[0] == starts[episode_id].node_path("ag")[0]
    gnn = PlannerModelEntry("GNN-b3", str(root / "GNN.pt"), beam_width=3)
    cfg = eval_config(root, models=(gnn,), attention_model=None)
    with pytest.raises(ValueError, match="'GNN-b3'.*beam search applies to the cmtp variants"):
        evaluate_planners(cfg, source, tmp_path / "g", seed=0)
    with pytest.raises(ValueError, match="beam_width=0 must be null or an integer >= 1"):
        PlannerModelEntry("CMTP", "x.pt", beam_width=0)


def test_planner_eval_job_writes_results_and_pictures(trained, tmp_path):
    root, _ = trained
    cfg = eval_config(root, kinds=("ag",), splits=("val_unseen",))
    recipe = recipe_from_dict(
        {
            "job": "planner_eval",
            "name": "planner_eval",
            "runs_dir": str(tmp_path),
            "tracking": {"backends": ["csv"]},
            "dataset": cfg.dataset,
            "maps_cache": cfg.maps_cache,
            "models": [{"name": m.name, "checkpoint": m.checkpoint} for m in cfg.models],
            "kinds": ["ag"],
            "splits": ["val_unseen"],
            "bootstrap_resamples": 100,
            "attention_episodes": 1,
        },
        "test",
    )
    run_dir, summary = run_recipe(recipe)
    rows = json.loads((run_dir / "results.json").read_text())
    assert {"model", "map", "split", "sr", "os", "ne", "episodes"} <= set(rows[0])
    assert summary["attention_pictures"] == 1
    assert len(list((run_dir / "images" / "attention").glob("ag_episode*.png"))) == 1
    again, _ = run_recipe(recipe)  # same seed, same results
    assert json.loads((again / "results.json").read_text()) == rows


def renumbered_checkpoint(path: Path, out: Path, seed: int = 0, words: bool = True) -> Path:
    """The checkpoint at `path` with its vocabulary's ids shuffled (<pad> and <unk> kept), its
    word embedding rows moved with them: the same model, reading another vocabulary's ids; with
    `words` False, as older files were, with the vocabulary's digest only."""
    state = torch.load(path, weights_only=True)
    old = state["vocab_words"]
    order = [0, 1, *(2 + np.random.default_rng(seed).permutation(len(old) - 2))]  # new -> old
    key = "language.word.weight"
    state["model"][key] = state["model"][key][order].clone()
    state["vocab_words"] = [old[i] for i in order]
    state["vocab_digest"] = "0123456789abcdef"
    if not words:
        del state["vocab_words"]
    torch.save(state, out)
    return out


def test_a_model_of_another_vocabulary_reads_the_datasets_words(
    trained, planner_train_config, tmp_path
):
    """Dataset vocabularies number the same words differently once their train instructions
    differ; evaluation translates ids by word, so a renumbered model plans exactly as before."""
    root, source = trained
    entries = tuple(
        PlannerModelEntry(
            name, str(renumbered_checkpoint(root / f"{name}.pt", tmp_path / f"{name}.pt"))
        )
        for name in ("GNN", "CMTP")
    )
    originals = tuple(
        PlannerModelEntry(f"{e.name} (own)", str(root / f"{e.name}.pt")) for e in entries
    )
    cfg = eval_config(
        root, models=entries + originals, kinds=("ag",), splits=("val_seen",), attention_model=None
    )
    result = evaluate_planners(cfg, source, tmp_path / "eval", seed=0)
    assert [r["tokens_translated"] for r in result.rows] == [True, True, False, False]
    plans = json.loads((tmp_path / "eval" / "plans.json").read_text())
    for e in entries:
        assert plans[e.name] == plans[f"{e.name} (own)"]


def test_an_older_checkpoint_of_another_vocabulary_is_refused(trained, tmp_path):
    root, source = trained
    old = renumbered_checkpoint(root / "CMTP.pt", tmp_path / "old.pt", words=False)
    cfg = eval_config(root, models=(PlannerModelEntry("old", str(old)),), attention_model=None)
    with pytest.raises(
        ValueError,
        match=r"'old'.*another vocabulary \(digest 0123456789abcdef, dataset \S+data\)"
        r".*evaluate it on the dataset it was trained on",
    ):
        evaluate_planners(cfg, source, tmp_path / "eval", seed=0)


def test_planner_recipes_load():
    for name, variant in [
        ("planner_cmtp", "cmtp"),
        ("planner_cmtp_bce", "cmtp_bce"),
        ("planner_cmtp_r", "cmtp_r"),
        ("planner_cmtp_ns", "cmtp_ns"),
        ("planner_gnn", "gnn"),
    ]:
        recipe = load_recipe(RECIPES / f"{name}.yaml")
        assert recipe.job == "planner_train" and recipe.config.planner.variant == variant
        assert recipe.config.planner.d_model == 128  # the cpu preset
        assert recipe.config.planner.dropout == (0.1 if variant == "gnn" else 0.0)
    evaluation = load_recipe(RECIPES / "planner_eval.yaml")
    assert [m.name for m in evaluation.config.models] == [
        "GNN",
        "CMTP",
        "CMTP-BCE",
        "CMTP-R",
        "CMTP-NS",
    ]
    exports = {
        load_recipe(RECIPES / f"{n}.yaml").config.export
        for n in (
            "planner_cmtp",
            "planner_cmtp_bce",
            "planner_cmtp_r",
            "planner_cmtp_ns",
            "planner_gnn",
        )
    }
    assert {m.checkpoint for m in evaluation.config.models} == exports


def test_plans_part_at_their_first_different_node():
    from topovln.evaluate.compare import parting_index

    assert parting_index([3, 1, 4], [3, 2, 4]) == 1
    assert parting_index([3, 1, 4], [3, 1, 4, 5]) == 3
    assert parting_index([3, 1], [3, 1]) == 2
    assert parting_index([3], [2]) == 0


def test_compare_names_a_missing_plan(evaluated, tmp_path):
    """A planner_eval run whose plans.json lacks an episode of its episode_results.json is an
    error naming the file, the model and the episode."""
    import shutil

    from topovln.evaluate.compare import compare_runs

    out, _ = evaluated
    broken = tmp_path / "broken"
    shutil.copytree(out, broken)
    plans = json.loads((broken / "plans.json").read_text())
    kind = next(iter(plans["GNN"]))
    split = next(iter(plans["GNN"][kind]))
    episode_id = next(iter(plans["GNN"][kind][split]))
    del plans["GNN"][kind][split][episode_id]
    (broken / "plans.json").write_text(json.dumps(plans))
    with pytest.raises(
        ValueError,
        match=rf"plans.json: model 'GNN' has no plan for {kind} / {split} episode {episode_id}",
    ):
        compare_runs(broken, broken, "CMTP", "GNN")
    (broken / "plans.json").unlink()
    with pytest.raises(FileNotFoundError, match="plans.json: no such file"):
        compare_runs(broken, broken, "CMTP", "GNN")


def test_each_model_reads_edges_in_its_own_frame(trained, tmp_path, monkeypatch):
    import topovln.evaluate.planner as planner_eval

    root, source = trained
    state = read_planner_checkpoint(root / "GNN.pt")
    state["planner_config"]["edge_frame"] = "start"
    save_planner_checkpoint(tmp_path / "GNN-start.pt", state)
    frames = []

    def recording(*args, **kwargs):
        frames.append(kwargs["edge_frame"])
        return load_planner_data(*args, **kwargs)

    monkeypatch.setattr(planner_eval, "load_planner_data", recording)
    models = (
        PlannerModelEntry("GNN", str(root / "GNN.pt")),
        PlannerModelEntry("GNN (start frame)", str(tmp_path / "GNN-start.pt")),
    )
    cfg = eval_config(
        root, models=models, kinds=("ag",), splits=("val_seen",), attention_model=None
    )
    rows = evaluate_planners(cfg, source, tmp_path, seed=0).rows
    assert frames == ["world", "start"] and [r["model"] for r in rows] == [m.name for m in models]
    # The synthetic episodes all start facing +x, where the two frames are one: the same plans.
    plans = json.loads((tmp_path / "plans.json").read_text())
    assert plans["GNN"] == plans["GNN (start frame)"]
