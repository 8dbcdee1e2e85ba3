"""vln_eval end to end on the tiny real dataset (SAPIEN-rendered VLNEnv workers, TorchRL
ParallelEnv): Table 3 files, the oracle agent's success, metrics that agree with the leaderboard
file, user components registered from one file, the navigate command, and bad input."""

from __future__ import annotations

import json
import textwrap
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import yaml

from topovln.cli import main
from topovln.data.files import load_ground_truth, load_scene, load_split, load_vocab
from topovln.data.vlnce import vlnce_to_world
from topovln.evaluate.metrics import ndtw, path_length
from topovln.evaluate.vln import dedup
from topovln.language.vocab import Vocab
from topovln.world import NavGrid


def write_recipe(setup, tmp_path: Path, agents: list[dict], **extra) -> Path:
    recipe = {
        "job": "vln_eval",
        "name": "vln_eval",
        "seed": 0,
        "tracking": {"backends": ["csv"]},
        "runs_dir": str(tmp_path / "runs"),
        "dataset": str(setup["data"]),
        "maps_cache": setup["maps"],
        "agents": agents,
        "kinds": ["ag"],
        "splits": ["val_unseen"],
        "workers": 2,
        "pictures": 1,
        "videos": 1,
        "bootstrap_resamples": 50,
        **extra,
    }
    path = tmp_path / "vln_eval.yaml"
    path.write_text(yaml.safe_dump(recipe))
    return path


def run_dir(tmp_path: Path) -> Path:
    (run,) = (tmp_path / "runs").iterdir()
    return run


def agents(setup) -> list[dict]:
    learned = {"name": "learned", "checkpoint": str(setup["controller"])}
    cmtp = {"name": "cmtp", "checkpoint": str(setup["planner"])}
    return [
        {"planner": {"name": "shortest_path"}, "controller": {"name": "expert"}},
        {"planner": cmtp, "controller": learned},
        {"planner": cmtp, "controller": {"name": "expert"}},
    ]


@pytest.fixture(scope="module")
def evaluated(vln_setup, tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("vln-eval")
    assert main(["run", str(write_recipe(vln_setup, tmp, agents(vln_setup)))]) == 0
    return run_dir(tmp)


def test_the_run_writes_table_3(evaluated, vln_setup):
    rows = json.loads((evaluated / "results.json").read_text())
    n = len(load_split(vln_setup["data"], "val_unseen"))
    assert [r["agent"] for r in rows] == [
        "Shortest path + Expert",
        "CMTP + Learned (sigma2=3)",
        "CMTP + Expert",
    ]
    for r in rows:
        assert {"planner", "controller", "map", "split", "episodes", "ps", "cs", "sr", "os"} <= set(
            r
        )
        assert {"ne", "spl", "ndtw", "sdtw"} <= set(r)
        assert r["episodes"] + r["skipped"] == n and all(0 <= r[k] <= 1 for k in ("sr", "spl"))
    oracle, learned, _ = rows
    assert oracle["oracle"] and not learned["oracle"]
    assert oracle["sr"] >= 0.95 and oracle["ps"] == 1.0  # else the env, maps or metrics are wrong
    table = (evaluated / "table.md").read_text()
    assert "Shortest path + Expert (diagnostic)" in table and "CMTP + Learned (sigma2=3) |" in table
    assert len(list((evaluated / "predictions").glob("*.json"))) == 3
    assert list((evaluated / "images").rglob("*.png")) and list(
        (evaluated / "videos").rglob("*.mp4")
    )


def test_metrics_agree_with_the_leaderboard_file(evaluated, vln_setup):
    """SR, NE, nDTW and path length recomputed from the predictions file and the split's
    _gt.json.gz are the run's numbers."""
    data = vln_setup["data"]
    episodes = {ep.episode_id: ep for ep in load_split(data, "val_unseen")}
    gt = load_ground_truth(data, "val_unseen")
    cfg = vln_setup["config"]
    grids: dict[str, NavGrid] = {}
    for row in json.loads((evaluated / "results.json").read_text()):
        name = row["agent"].lower().replace(" + ", "-").replace(" ", "-")
        name = "".join(c if c.isalnum() else "-" for c in name).strip("-")
        name = "-".join(p for p in name.split("-") if p)
        pred = json.loads((evaluated / "predictions" / f"{name}_ag_val_unseen.json").read_text())
        assert len(pred) == row["episodes"]
        sr, ne, nd, pl = [], [], [], []
        for eid, steps in pred.items():
            ep = episodes[int(eid)]
            if ep.scene_id not in grids:
                h = cfg.house
                grids[ep.scene_id] = NavGrid.from_house(
                    load_scene(data, ep.scene_id), h.nav_cell, h.agent_radius
                )
            xy = np.array([vlnce_to_world(s["position"]) for s in steps])
            assert not any(s["stop"] for s in steps[:-1])
            np.testing.assert_allclose(xy[0], ep.start_position, atol=1e-5)
            dist = grids[ep.scene_id].geodesic_distance(xy[-1], np.asarray(ep.goal_position))
            ne.append(dist)
            sr.append(float(steps[-1]["stop"] and dist < ep.goal_radius))
            nd.append(ndtw(dedup(xy), gt[int(eid)].locations))
            pl.append(path_length(xy))
        assert row["sr"] == pytest.approx(np.mean(sr))
        assert row["ne"] == pytest.approx(np.mean(ne), rel=1e-6)
        assert row["ndtw"] == pytest.approx(np.mean(nd), rel=1e-6)
        assert row["path_length"] == pytest.approx(np.mean(pl), rel=1e-6)


STAY = '''
"""A planner that plans nothing: the plan is the start node, so the agent stops at once."""
import torch
from tensordict.nn import TensorDictModule
from torch import nn

from topovln import keys
from topovln.policies.registry import BuiltPlanner, register_planner


class StayAtStart(nn.Module):
    def forward(self, start):
        return start[:, None], torch.ones_like(start)


@register_planner("stay")
def stay(spec, context):
    module = TensorDictModule(
        StayAtStart(), in_keys=[keys.PLAN_START], out_keys=[keys.PLAN_NODES, keys.PLAN_LENGTH]
    )
    return BuiltPlanner(module, label="Stay")
'''


def test_episode_results_pair_two_agents(evaluated, tmp_path, capsys):
    """episode_results.json holds every agent's episodes with the metrics results.json averages,
    and `topovln compare` pairs two agents of the run (and refuses to guess which)."""
    rows = json.loads((evaluated / "results.json").read_text())
    episodes = json.loads((evaluated / "episode_results.json").read_text())
    for r in rows:
        mine = [e for e in episodes if e["agent"] == r["agent"] and e["map"] == r["map"]]
        assert len(mine) == r["episodes"] and {e["split"] for e in mine} == {r["split"]}
        for name in ("sr", "spl", "ndtw", "ps"):
            assert np.mean([e[name] for e in mine]) == pytest.approx(r[name])
    oracle, learned = rows[0]["agent"], rows[1]["agent"]
    argv = ["compare", str(evaluated), "--agent-a", oracle, "--agent-b", learned]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    (cell,) = out["cells"]
    assert (out["agent_a"], out["agent_b"], cell["map"], cell["split"]) == (
        oracle,
        learned,
        "ag",
        "val_unseen",
    )
    assert (cell["success_a"], cell["success_b"]) == pytest.approx((rows[0]["sr"], rows[1]["sr"]))
    assert cell["only_a"] - cell["only_b"] == round(
        cell["episodes"] * (rows[0]["sr"] - rows[1]["sr"])
    )
    assert main(["compare", str(evaluated)]) == 2
    assert "holds agents" in capsys.readouterr().err
    assert main(["compare", str(evaluated), "--agent-a", "GNN + Expert"]) == 2
    assert "no agent 'GNN + Expert'" in capsys.readouterr().err
    row = {"setting": "unbiased", "map": "ag", "split": "unseen", "scene": 0, "episode": 0}
    (tmp_path / "episode_results.json").write_text(json.dumps([row | {"success": 1.0}]))
    assert main(["compare", str(tmp_path), str(evaluated), "--agent-b", oracle]) == 2
    assert "is a controller_eval run" in capsys.readouterr().err


def test_a_new_planner_is_one_file_and_one_recipe_key(vln_setup, tmp_path):
    """The README's example component, registered from its file through `imports`."""
    plugin = tmp_path / "stay_planner.py"
    plugin.write_text(textwrap.dedent(STAY))
    recipe = write_recipe(
        vln_setup,
        tmp_path,
        [
            {
                "planner": {"name": "stay"},
                "controller": {"name": "learned", "checkpoint": str(vln_setup["controller"])},
            }
        ],
        imports=[str(plugin)],
        pictures=0,
        workers=1,
        backend="serial",
    )
    assert main(["run", str(recipe)]) == 0
    (row,) = json.loads((run_dir(tmp_path) / "results.json").read_text())
    # A one-node plan is finished at once: the controller's plan finisher STOPs at step 1.
    assert row["agent"] == "Stay + Learned (sigma2=3)" and row["steps"] == 1.0


def test_navigate_runs_and_pictures_one_episode(vln_setup, tmp_path, capsys):
    episode = next(
        ep.episode_id
        for ep in load_split(vln_setup["data"], "val_unseen")
        if ep.node_path("ag") is not None
    )
    out = tmp_path / "watch"
    args = ["navigate", "--data", str(vln_setup["data"]), "--episode", str(episode)]
    args += ["--planner", "shortest_path", "--controller", "expert", "--out", str(out)]
    assert main(args + ["--maps-cache", vln_setup["maps"]]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["episode"] == episode and metrics["sr"] == 1.0
    assert (out / "episode.png").is_file() and (out / "episode.mp4").stat().st_size > 0
    assert str(episode) in json.loads((out / "predictions.json").read_text())


def bad_run(vln_setup, tmp_path, capsys, agents, **extra) -> str:
    recipe = write_recipe(vln_setup, tmp_path, agents, workers=1, backend="serial", **extra)
    assert main(["run", str(recipe)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("topovln: error:")
    return err


def test_a_controller_file_given_as_the_planner(vln_setup, tmp_path, capsys):
    agent = {
        "planner": {"name": "cmtp", "checkpoint": str(vln_setup["controller"])},
        "controller": {"name": "expert"},
    }
    err = bad_run(vln_setup, tmp_path, capsys, [agent])
    assert "not a topovln planner checkpoint" in err


def test_a_planner_file_given_as_the_controller(vln_setup, tmp_path, capsys):
    agent = {
        "planner": {"name": "shortest_path"},
        "controller": {"name": "learned", "checkpoint": str(vln_setup["planner"])},
    }
    assert "not a topovln controller checkpoint" in bad_run(vln_setup, tmp_path, capsys, [agent])


def _rewritten_planner(vln_setup, tmp_path, **changes) -> str:
    import torch

    state = torch.load(vln_setup["planner"], weights_only=True)
    state.update(changes)
    path = tmp_path / "changed.pt"
    torch.save(state, path)
    return str(path)


def test_an_older_planner_trained_with_another_vocabulary(vln_setup, tmp_path, capsys):
    # Checkpoints before recorded vocabulary words: refused (since, translated: test_planner)
    ckpt = _rewritten_planner(
        vln_setup, tmp_path, vocab_digest="0123456789abcdef", vocab_words=None
    )
    agent = {"planner": {"name": "cmtp", "checkpoint": ckpt}, "controller": {"name": "expert"}}
    assert "another vocabulary" in bad_run(vln_setup, tmp_path, capsys, [agent])


def test_a_map_kind_the_planner_was_not_trained_for(vln_setup, tmp_path, capsys):
    ckpt = _rewritten_planner(vln_setup, tmp_path, map_kind="predefined")
    agent = {"planner": {"name": "cmtp", "checkpoint": ckpt}, "controller": {"name": "expert"}}
    assert "trained on 'predefined' maps, not on 'ag'" in bad_run(
        vln_setup, tmp_path, capsys, [agent]
    )


def test_an_unknown_component_name(vln_setup, tmp_path, capsys):
    agent = {"planner": {"name": "cmpt"}, "controller": {"name": "expert"}}
    err = bad_run(vln_setup, tmp_path, capsys, [agent])
    assert "unknown planner 'cmpt'" in err and "did you mean 'cmtp'" in err


def test_an_episode_id_not_in_the_split(vln_setup, tmp_path, capsys):
    agent = {"planner": {"name": "shortest_path"}, "controller": {"name": "expert"}}
    err = bad_run(vln_setup, tmp_path, capsys, [agent], episode_ids=[987654])
    assert "episode ids [987654] are not in split 'val_unseen'" in err


def test_navigate_an_unknown_episode(vln_setup, tmp_path, capsys):
    args = ["navigate", "--data", str(vln_setup["data"]), "--episode", "987654", "--planner"]
    args += ["shortest_path", "--controller", "expert", "--out", str(tmp_path)]
    assert main(args) == 2
    assert "no episode with id 987654" in capsys.readouterr().err


def test_an_end_to_end_agent_runs_once_without_a_map(vln_setup, tmp_path):
    e2e = {"policy": {"name": "seq2seq", "checkpoint": str(vln_setup["e2e"])}}
    oracle = {"planner": {"name": "shortest_path"}, "controller": {"name": "expert"}}
    recipe = write_recipe(
        vln_setup,
        tmp_path,
        [e2e, oracle],
        kinds=["ag", "predefined"],
        max_steps=40,
        workers=1,
        backend="serial",
    )
    assert main(["run", str(recipe)]) == 0
    run = run_dir(tmp_path)
    rows = json.loads((run / "results.json").read_text())
    mine = [r for r in rows if r["agent"] == "Seq2Seq (end-to-end)"]
    assert [r["map"] for r in mine] == ["ag"]  # it reads no map: one row per split
    (row,) = mine
    assert row["policy"] == "Seq2Seq" and row["planner"] is None and not row["uses_map"]
    assert row["ps"] is None and row["cs"] is None and 0 <= row["sr"] <= 1
    assert 1 <= row["steps"] <= 40 and row["episodes"] >= 1
    assert {r["map"] for r in rows if r["uses_map"]} == {"ag", "predefined"}
    table = (run / "table.md").read_text()
    line = next(t for t in table.splitlines() if "Seq2Seq (end-to-end)" in t)
    assert line.startswith("| AG |") and "| - | - |" in line
    preds = json.loads((run / "predictions" / "seq2seq-end-to-end_ag_val_unseen.json").read_text())
    assert len(preds) == row["episodes"]


def test_a_controller_file_given_as_the_policy(vln_setup, tmp_path, capsys):
    agent = {"policy": {"name": "seq2seq", "checkpoint": str(vln_setup["controller"])}}
    assert "not a topovln end-to-end agent checkpoint" in bad_run(
        vln_setup, tmp_path, capsys, [agent]
    )


def test_a_policy_and_a_planner_in_one_agent(vln_setup, tmp_path, capsys):
    agent = {
        "policy": {"name": "cma", "checkpoint": str(vln_setup["e2e"])},
        "planner": {"name": "shortest_path"},
    }
    err = bad_run(vln_setup, tmp_path, capsys, [agent])
    assert "give either planner and controller, or policy alone" in err


def test_a_seq2seq_file_given_as_cma(vln_setup, tmp_path, capsys):
    agent = {"policy": {"name": "cma", "checkpoint": str(vln_setup["e2e"])}}
    assert "holds a 'seq2seq' agent, not 'cma'" in bad_run(vln_setup, tmp_path, capsys, [agent])


@pytest.mark.parametrize(
    ("workers", "every_agent"),
    [
        # Two agents (a learned controller's and a recurrent one's): spawned workers start
        # an env and the agent each, per agent.
        pytest.param({"inference": "workers"}, False, id="local-processes"),
        # A local Ray instance and two actors per agent: about 2 minutes.
        pytest.param({"collector": {"backend": "ray"}}, True, id="ray", marks=pytest.mark.slow),
    ],
)
def test_agents_in_the_workers_give_the_driver_results(vln_setup, tmp_path, workers, every_agent):
    """Agents run by the workers (each builds its VLNEnv and the agent, runs its share; local
    processes or Ray actors) give the rows and the leaderboard files of the run whose agents
    are batched in the driver over a ParallelEnv, every episode once."""
    e2e = {"policy": {"name": "seq2seq", "checkpoint": str(vln_setup["e2e"])}}
    tested = [*agents(vln_setup), e2e] if every_agent else [agents(vln_setup)[1], e2e]
    out = {}
    for name, where in (("driver", {"inference": "driver"}), ("workers", workers)):
        root = tmp_path / name
        root.mkdir()
        recipe = write_recipe(
            vln_setup,
            root,
            tested,
            max_steps=60,
            pictures=0,
            videos=0,
            threads=1,
            **where,
        )
        assert main(["run", str(recipe)]) == 0
        run = run_dir(root)
        preds = {p.name: json.loads(p.read_text()) for p in (run / "predictions").glob("*.json")}
        out[name] = (json.loads((run / "results.json").read_text()), preds)
    (driver_rows, driver_preds), (worker_rows, worker_preds) = out["driver"], out["workers"]
    assert worker_preds == driver_preds and len(worker_preds) == len(tested)
    assert worker_rows == driver_rows


@pytest.mark.parametrize(
    ("settings", "match"),
    [
        ({"collector": {"backend": "ray"}, "backend": "serial"}, "backend='serial'"),
        ({"inference": "workers", "backend": "serial"}, "backend='serial'"),
        ({"collector": {"backend": "ray"}, "inference": "driver"}, "inference='driver'"),
        ({"inference": "gpu"}, "inference='gpu': expected one of"),
    ],
)
def test_where_the_agents_run_is_one_choice(settings, match):
    from topovln.collectors import CollectorBackend
    from topovln.evaluate.vln import VLNEvalConfig

    if "collector" in settings:
        settings = {**settings, "collector": CollectorBackend(**settings["collector"])}
    with pytest.raises(ValueError, match=match):
        VLNEvalConfig(**settings)


def test_auto_runs_the_agents_in_the_workers_on_the_cpu():
    import torch

    from topovln.collectors import CollectorBackend
    from topovln.evaluate.vln import VLNEvalConfig, in_workers

    cpu, gpu = torch.device("cpu"), torch.device("cuda")
    assert in_workers(VLNEvalConfig(), cpu) and not in_workers(VLNEvalConfig(), gpu)
    assert not in_workers(VLNEvalConfig(backend="serial"), cpu)
    assert in_workers(VLNEvalConfig(collector=CollectorBackend(backend="ray")), gpu)
    assert not in_workers(VLNEvalConfig(inference="driver"), cpu)


def test_episode_stride_spreads_a_subset_over_the_split():
    from types import SimpleNamespace

    from topovln.evaluate.vln import VLNEvalConfig, _selected

    class Source:
        def episodes(self, split):
            return [SimpleNamespace(episode_id=i) for i in range(100, 200)]

    def ids(**settings):
        chosen = _selected(Source(), "val_unseen", VLNEvalConfig(**settings))
        return [ep.episode_id for ep in chosen]

    assert ids(episode_stride=30) == [100, 130, 160, 190]
    # A stride of half holds the other's episodes: more episodes keep the earlier ones.
    assert set(ids(episode_stride=30)) < set(ids(episode_stride=15))
    assert ids(episode_stride=15, episodes=2) == [100, 115]
    assert ids(episode_ids=[101, 102, 150, 199], episode_stride=2) == [101, 150]
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="episode_stride"):
            VLNEvalConfig(episode_stride=bad)


def test_a_planner_of_another_vocabulary_reads_the_datasets_ids_by_word(vln_setup):
    import torch

    from topovln.modules.planner.checkpoint import load_planner
    from topovln.policies.registry import AgentContext, PlannerSpec, build_planner_component

    model, pcfg, _, meta = load_planner(vln_setup["planner"])
    words = load_vocab(vln_setup["data"]).words
    spec = PlannerSpec("cmtp", str(vln_setup["planner"]))

    def word_rows(ctx: AgentContext) -> torch.Tensor:
        return build_planner_component(spec, ctx).module.module.model.language.word.weight

    own = AgentContext("ag", pcfg.max_steps + 1, Vocab(words))
    assert torch.equal(word_rows(own), model.language.word.weight)
    # The same words numbered otherwise (another dataset's train instructions): read by word.
    other = (*words[:2], *reversed(words[2:]))
    ctx = AgentContext("ag", pcfg.max_steps + 1, Vocab(other))
    rows = [words.index(w) for w in other]
    assert torch.equal(word_rows(ctx), model.language.word.weight[rows])


def test_connected_cmtp_planner_is_labelled_and_checked(vln_setup):
    from dataclasses import replace

    from topovln.modules.planner.checkpoint import load_planner
    from topovln.policies.registry import AgentContext, PlannerSpec, build_planner_component

    _, pcfg, _, meta = load_planner(vln_setup["planner"])
    ctx = AgentContext("ag", pcfg.max_steps + 1, load_vocab(vln_setup["data"]))
    spec = PlannerSpec("cmtp", str(vln_setup["planner"]), connect_hops=True)
    built = build_planner_component(spec, ctx)
    assert built.label == "CMTP (connected)"
    assert built.module.module.model.config.connect_hops
    plain = build_planner_component(replace(spec, connect_hops=False), ctx)
    assert plain.label == "CMTP" and not plain.module.module.model.config.connect_hops
    with pytest.raises(ValueError, match="connect_hops applies to learned cmtp planners"):
        build_planner_component(PlannerSpec("shortest_path", connect_hops=True), ctx)


def test_goal_decoding_cmtp_planner_needs_a_goal_head(vln_setup, tmp_path):
    from dataclasses import replace

    from topovln.modules.planner import build_planner
    from topovln.modules.planner.checkpoint import (
        load_planner,
        read_planner_checkpoint,
        save_planner_checkpoint,
    )
    from topovln.policies.registry import AgentContext, PlannerSpec, build_planner_component

    _, pcfg, _, meta = load_planner(vln_setup["planner"])
    ctx = AgentContext("ag", pcfg.max_steps + 1, load_vocab(vln_setup["data"]))
    plain = PlannerSpec("cmtp", str(vln_setup["planner"]), goal_decoding=True)
    with pytest.raises(ValueError, match="goal_decoding=True: .* goal_loss_weight > 0"):
        build_planner_component(plain, ctx)
    state = read_planner_checkpoint(vln_setup["planner"])
    goal_cfg = replace(pcfg, goal_loss_weight=1.0)
    state["planner_config"] = asdict(goal_cfg)
    state["model"] = build_planner(goal_cfg).state_dict()
    save_planner_checkpoint(tmp_path / "goal.pt", state)
    built = build_planner_component(replace(plain, checkpoint=str(tmp_path / "goal.pt")), ctx)
    assert built.label == "CMTP (goal decoding)"
    assert built.module.module.model.config.goal_decoding
    with pytest.raises(ValueError, match="goal_decoding applies to learned cmtp planners"):
        build_planner_component(PlannerSpec("shortest_path", goal_decoding=True), ctx)
    five = replace(plain, checkpoint=str(tmp_path / "goal.pt"), goal_candidates=5)
    built = build_planner_component(five, ctx)
    assert built.label == "CMTP (goal decoding) (5 goal candidates)"
    assert built.module.module.model.config.goal_candidates == 5
    with pytest.raises(ValueError, match="goal_candidates=5: reranks"):
        build_planner_component(replace(five, goal_decoding=False), ctx)
    with pytest.raises(ValueError, match="goal_candidates applies to learned cmtp planners"):
        build_planner_component(PlannerSpec("shortest_path", goal_candidates=5), ctx)
    replanned = build_planner_component(replace(five, goal_candidates=1, goal_replan=True), ctx)
    assert replanned.label == "CMTP (goal decoding) (replanned)"
    assert replanned.module.module.model.config.goal_replan
    with pytest.raises(ValueError, match="goal_replan applies to learned cmtp planners"):
        build_planner_component(PlannerSpec("shortest_path", goal_replan=True), ctx)


def test_a_start_frame_planner_gets_an_env_of_start_frame_edges(vln_setup, tmp_path):
    from dataclasses import replace

    from topovln.evaluate.vln import Agent, EnvNeeds, VLNEvalConfig, env_config
    from topovln.modules.planner.checkpoint import (
        load_planner,
        read_planner_checkpoint,
        save_planner_checkpoint,
    )
    from topovln.policies.registry import (
        AgentContext,
        ControllerSpec,
        PlannerSpec,
        build_controller_component,
        build_planner_component,
    )

    _, pcfg, _, _ = load_planner(vln_setup["planner"])
    state = read_planner_checkpoint(vln_setup["planner"])
    state["planner_config"] = asdict(replace(pcfg, edge_frame="start"))
    save_planner_checkpoint(tmp_path / "start.pt", state)
    ctx = AgentContext("ag", pcfg.max_steps + 1, load_vocab(vln_setup["data"]))
    controller = build_controller_component(ControllerSpec("expert"), ctx)

    def env_frame(checkpoint) -> str:
        planner = build_planner_component(PlannerSpec("cmtp", str(checkpoint)), ctx)
        needs = EnvNeeds.of(Agent(planner=planner, controller=controller))
        return env_config(VLNEvalConfig(), needs, "ag", "val_unseen", ()).edge_frame

    assert env_frame(vln_setup["planner"]) == "world"
    assert env_frame(tmp_path / "start.pt") == "start"
    # Agents without a learned planner read no edges and share the learned agents' env.
    oracle = build_planner_component(PlannerSpec("shortest_path"), ctx)
    assert EnvNeeds.of(Agent(planner=oracle, controller=controller)).edge_frame is None
