"""Controller evaluation: results.json rows, the Table 2 layout, pictures."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from topovln import keys
from topovln.envs import NavEnvConfig
from topovln.envs.plan_follow import EXPERT_K, METRICS, PlanFollowConfig
from topovln.evaluate.controller import (
    ControllerEvalConfig,
    controller_policy,
    evaluate_controller,
    failure_kind,
    results_table,
    setting_name,
    summarize,
)
from topovln.maps import ExplorationConfig, MapsConfig
from topovln.modules.controller import ControllerConfig, HighLevelController, RotationEnsemble
from topovln.sim import Action, PanoramaConfig, SimConfig
from topovln.train import EpisodeResult, save_controller


def result(
    kind: int,
    success: bool,
    steps: float = 10.0,
    path: float = 4.0,
    stopped: bool = True,
    distance: float = 0.0,
    collisions: float = 0.0,
) -> EpisodeResult:
    metrics = dict.fromkeys(METRICS, 0.0)
    metrics.update(
        success=float(success),
        steps=steps,
        collisions=collisions,
        path_length=path,
        shortest_path=2.0,
        nodes_reached=2.0,
        distance_to_goal=distance,
    )
    return EpisodeResult(
        env=0,
        scene=3,
        kind=kind,
        task_id=0,
        plan_length=3,
        plan_positions=np.zeros((3, 2)),
        metrics=metrics,
        stopped=stopped,
    )


def test_rows_and_table_follow_the_paper_layout():
    rows = summarize([result(0, True), result(0, False), result(2, True)], "sigma2=3", "seen")
    rows += summarize([result(0, True), result(2, False)], "sigma2=3", "unseen")
    rows += summarize([result(0, False)], setting_name(None), "seen")
    pointgoal = rows[0]
    assert (pointgoal["setting"], pointgoal["map"], pointgoal["split"]) == (
        "sigma2=3",
        "pointgoal",
        "seen",
    )
    assert pointgoal["success"] == 0.5 and pointgoal["episodes"] == 2
    low, high = pointgoal["success_ci"]
    assert 0 < low < 0.5 < high < 1
    assert pointgoal["spl"] == pytest.approx(0.5 * 2.0 / 4.0)
    assert pointgoal["progress"] == pytest.approx(1.0)
    assert [r["map"] for r in rows] == [
        "pointgoal",
        "predefined",
        "pointgoal",
        "predefined",
        "pointgoal",
    ]
    table = results_table(rows)
    assert "| | sigma2=3 | unbiased |" in table
    assert "| Pointgoal | 50.0 / 100.0 | 0.0 / - |" in table
    assert "| Predefined | 100.0 / 0.0 | - / - |" in table
    assert setting_name(5.0) == "sigma2=5" and setting_name(2.5) == "sigma2=2.5"


def test_rows_say_where_the_failures_end():
    episodes = [
        result(0, True, distance=0.5),
        result(0, False, stopped=False, distance=3.0, steps=300, collisions=99),
        result(0, False, stopped=False, distance=5.0, steps=300, collisions=100),
        result(0, False, distance=1.0, collisions=10),
        result(1, True),
    ]
    pointgoal, ag = summarize(episodes, "unbiased", "unseen")
    assert pointgoal["stopped"] == pytest.approx(2 / 4)
    # a STOP is a STOP however much it collided; a third of the steps colliding is stuck
    assert [failure_kind(r) for r in episodes[1:4]] == ["lost", "stuck", "stopped"]
    assert pointgoal["failures_stopped"] == pytest.approx(1 / 3)
    assert pointgoal["failures_stuck"] == pytest.approx(1 / 3)
    assert pointgoal["failures_lost"] == pytest.approx(1 / 3)
    assert pointgoal["failures_distance_to_goal"] == pytest.approx(3.0)
    assert pointgoal["distance_to_goal"] == pytest.approx(9.5 / 4)
    assert ag["stopped"] == 1.0
    assert ag["failures_stopped"] is None and ag["failures_distance_to_goal"] is None
    assert ag["failures_stuck"] is None and ag["failures_lost"] is None


@pytest.fixture(scope="module")
def small_env(tmp_path_factory) -> PlanFollowConfig:
    return PlanFollowConfig(
        nav=NavEnvConfig(
            sim=SimConfig(pano=PanoramaConfig(height=16, width=48), sliding=True), max_steps=25
        ),
        map_pano=PanoramaConfig(height=32, width=96),
        maps_dir=str(tmp_path_factory.getbasetemp() / "plan-follow-maps"),
        maps=MapsConfig(
            exploration=ExplorationConfig(n_trajectories=4, waypoints_per_trajectory=3)
        ),
        min_hops=1,
    )


@pytest.fixture(scope="module")
def untrained_controller(tmp_path_factory) -> Path:
    ctrl = ControllerConfig.preset(
        "cpu",
        pano_height=16,
        pano_width=48,
        conv_channels=(8,) * 4,
        embed_dim=32,
        classifier_hidden=(32,),
        regressor_hidden=(32,),
    )
    path = tmp_path_factory.mktemp("controller") / "controller.pt"
    with torch.random.fork_rng():
        torch.manual_seed(0)
        save_controller(path, ctrl, HighLevelController(ctrl))
    return path


def test_evaluation_writes_results_for_every_setting_map_and_split(
    small_env, untrained_controller, tmp_path
):
    env = small_env
    cfg = ControllerEvalConfig(
        checkpoint=str(untrained_controller),
        env=env,
        seen_scenes=(3,),
        unseen_scenes=(3,),
        episodes=1,
        sigma2s=(None, 3.0),
        backend="serial",
        pictures=1,
    )
    rows = evaluate_controller(cfg, tmp_path / "run", seed=0)
    saved = json.loads((tmp_path / "run" / "results.json").read_text())
    assert saved == rows and len(rows) == 2 * 3 * 2
    keys = {(r["setting"], r["map"], r["split"]) for r in rows}
    assert keys == {
        (s, m, sp)
        for s in ("unbiased", "sigma2=3")
        for m in ("pointgoal", "ag", "predefined")
        for sp in ("seen", "unseen")
    }
    for r in rows:
        assert r["episodes"] == 1 and r["success"] in (0.0, 1.0)
        assert r["steps"] <= 25
    # Both settings ran the same tasks (the envs are reseeded per setting).
    by_cell = {
        (r["map"], r["split"]): r["shortest_path"] for r in rows if r["setting"] == "unbiased"
    }
    for r in rows:
        assert r["shortest_path"] == by_cell[r["map"], r["split"]] > 0
    # episode_results.json: every episode once, pairable across settings, summing to the rows.
    episodes = json.loads((tmp_path / "run" / "episode_results.json").read_text())
    assert len(episodes) == sum(r["episodes"] for r in rows)
    cells = {(e["setting"], e["map"], e["split"]): e for e in episodes}
    for r in rows:
        e = cells[r["setting"], r["map"], r["split"]]
        assert (e["success"], e["steps"], e["stopped"]) == (r["success"], r["steps"], r["stopped"])
    tasks = {
        (e["split"], e["scene"], e["map"], e["episode"]): e["shortest_path"]
        for e in episodes
        if e["setting"] == "unbiased"
    }
    assert len(tasks) == 6 and all(e["episode"] == 0 for e in episodes)
    for e in episodes:  # the same task in both settings: the same shortest path
        assert tasks[e["split"], e["scene"], e["map"], e["episode"]] == e["shortest_path"]
    assert "| AG |" in (tmp_path / "run" / "table.md").read_text()
    pictures = sorted((tmp_path / "run" / "episodes").glob("*.png"))
    assert len(pictures) == 2 * 3 * 2
    with pytest.raises(FileNotFoundError, match="no such controller"):
        evaluate_controller(
            ControllerEvalConfig(checkpoint=str(tmp_path / "none.pt"), env=env), tmp_path / "x", 0
        )


def test_sector_scores_on_fresh_expert_samples(
    small_env, untrained_controller, tmp_path, monkeypatch
):
    cfg = ControllerEvalConfig(
        checkpoint=str(untrained_controller),
        env=small_env,
        seen_scenes=(3,),
        unseen_scenes=(3,),
        episodes=0,
        sector_samples=30,
        backend="serial",
    )
    assert evaluate_controller(cfg, tmp_path / "run", seed=0) == []
    sectors = json.loads((tmp_path / "run" / "sectors.json").read_text())
    assert [r["split"] for r in sectors] == ["seen", "unseen"]
    for r in sectors:
        assert r["scenes"] == [3] and r["samples"] >= 30
        assert 0 <= r["phi_accuracy"] <= r["phi_within1"] <= 1 and r["rho_abs_error"] > 0
    # One house and one seed: the same samples, so the same scores.
    assert sectors[0] | {"split": "unseen"} == sectors[1]
    table = (tmp_path / "run" / "table.md").read_text()
    assert table.startswith("C_high on fresh expert samples") and "| seen | 1 |" in table
    with pytest.raises(ValueError, match="nothing to measure"):
        replace(cfg, sector_samples=0)
    # With a rotation ensemble the scores are the ensemble's, as its episodes would run it.
    import topovln.evaluate.controller as controller_eval

    scored, real = [], controller_eval.accuracy

    def recording(model, samples, name):
        scored.append(model)
        return real(model, samples, name)

    monkeypatch.setattr(controller_eval, "accuracy", recording)
    ensembled = replace(cfg, unseen_scenes=(), rotation_ensemble=8, mirror_ensemble=True)
    evaluate_controller(ensembled, tmp_path / "rot", seed=0)
    (row,) = json.loads((tmp_path / "rot" / "sectors.json").read_text())
    assert row["rotation_ensemble"] == 8 and sectors[0]["rotation_ensemble"] == 1
    assert row["mirror_ensemble"] and not sectors[0]["mirror_ensemble"]
    assert isinstance(scored[0], RotationEnsemble) and len(scored[0].shifts) == 8
    assert scored[0].mirrors == (False, True)
    with pytest.raises(ValueError, match="rotation_ensemble=7: must be an integer dividing 24"):
        replace(cfg, rotation_ensemble=7)


class NodeReader(torch.nn.Module):
    """C_high double: aims at the sector numbered like the subgoal panorama's painted node id."""

    def forward(self, o_prev, o_curr, o_k):
        node = o_k[:, 0, 0, 0].round().long()
        return torch.nn.functional.one_hot(node, 24).float() * 5, torch.full((len(node), 1), 9.0)


def test_the_oracle_controller_succeeds_in_the_real_env(small_env, untrained_controller, tmp_path):
    """With the expert's directions and localisation the rest of the pipeline (C_low, kinematics,
    plan finishing, success test) must succeed: a failure here is no learning problem."""
    cfg = ControllerEvalConfig(
        checkpoint=str(untrained_controller),
        env=replace(small_env, nav=replace(small_env.nav, max_steps=120)),
        seen_scenes=(3,),
        unseen_scenes=(),
        episodes=2,
        sigma2s=(None,),
        backend="serial",
        pictures=0,
        oracle="controller",
    )
    rows = evaluate_controller(cfg, tmp_path / "run", seed=0)
    assert [r["map"] for r in rows] == ["pointgoal", "ag", "predefined"]
    assert all(r["success"] == 1.0 for r in rows), json.dumps(rows)


def test_an_env_with_its_episodes_stops_stepping(small_env, monkeypatch):
    """run_episodes steps each env for its own episodes only (TorchRL partial steps), not until
    the slowest env is done: the finished ones neither step nor render."""
    from tensordict.nn import TensorDictModule

    from topovln.envs.plan_follow import PlanFollowEnv
    from topovln.train.collection import task_envs
    from topovln.train.rollouts import run_episodes

    steps: dict[int, int] = {}
    step = PlanFollowEnv._step

    def counted(self, tensordict):
        steps[id(self)] = steps.get(id(self), 0) + 1
        return step(self, tensordict)

    monkeypatch.setattr(PlanFollowEnv, "_step", counted)
    env = task_envs(small_env, (3,), labels=True)  # three envs: one a task kind
    env.set_seed(0)
    expert = TensorDictModule(
        lambda a: a.clone(), in_keys=[keys.EXPERT_ACTION], out_keys=["action"]
    )
    try:
        results = run_episodes(env, expert, episodes=2)
    finally:
        env.close()
    per_env = [sum(r.metrics["steps"] for r in results if r.env == b) for b in range(3)]
    assert len(set(per_env)) > 1  # the envs finish at different steps...
    assert sorted(steps.values()) == sorted(per_env)  # ...and each stepped for its own only


def test_oracle_localisation_takes_k_from_the_expert():
    ctrl = ControllerConfig.preset("cpu", pano_height=2, pano_width=24)
    pano = torch.arange(5.0).reshape(1, 5, 1, 1, 1).expand(1, 5, 2, 24, 4).clone()
    td = TensorDict(
        {
            keys.OBS_RGB: torch.zeros(1, 2, 24, 3, dtype=torch.uint8),
            keys.OBS_DEPTH: torch.ones(1, 2, 24, 1),
            keys.OBS_HEADING: torch.zeros(1, 1),
            keys.PLAN_PANO: pano,
            keys.PLAN_LENGTH: torch.tensor([[5]]),
            keys.PLAN_K: torch.tensor([[1]]),
            keys.CTRL_PHI_PREV: torch.tensor([[-1]]),
            EXPERT_K: torch.tensor([[3]]),
        },
        batch_size=[1],
    )
    with torch.no_grad():
        learned = controller_policy(ctrl, NodeReader(), oracle="none")(td.clone())
        oracle = controller_policy(ctrl, NodeReader(), oracle="localisation")(td.clone())
    assert learned[keys.PLAN_K].item() == 1 and learned[keys.CTRL_PHI_PREV].item() == 1
    assert oracle[keys.PLAN_K].item() == 3 and oracle[keys.CTRL_PHI_PREV].item() == 3


def test_oracle_controller_follows_the_expert_direction_and_localisation():
    ctrl = ControllerConfig.preset("cpu", pano_height=2, pano_width=24, sigma2=None)
    td = TensorDict(
        {
            keys.OBS_RGB: torch.zeros(2, 2, 24, 3, dtype=torch.uint8),
            keys.OBS_DEPTH: torch.ones(2, 2, 24, 1),
            keys.OBS_HEADING: torch.zeros(2, 1),
            keys.PLAN_PANO: torch.zeros(2, 5, 2, 24, 4),
            keys.PLAN_LENGTH: torch.tensor([[5], [5]]),
            keys.PLAN_K: torch.tensor([[1], [1]]),
            keys.CTRL_PHI_PREV: torch.tensor([[-1], [-1]]),
            EXPERT_K: torch.tensor([[2], [5]]),
            keys.EXPERT_PHI: torch.tensor([0, -1]),
            keys.EXPERT_RHO: torch.tensor([2.0, 0.0]),
        },
        batch_size=[2],
    )
    with torch.no_grad():
        out = controller_policy(ctrl, NodeReader(), oracle="controller")(td)
    # Facing sector 0 with the waypoint in sector 0: forward; the finished plan stops.
    assert out[keys.ACTION].tolist() == [int(Action.FORWARD), int(Action.STOP)]
    assert out[keys.PLAN_K].flatten().tolist() == [2, 5]
    assert out[keys.CTRL_PHI_PREV][0].item() == 0


def test_unknown_oracle_is_an_error():
    with pytest.raises(ValueError, match="oracle='perfect'"):
        ControllerEvalConfig(oracle="perfect")


def test_unknown_low_level_is_an_error():
    with pytest.raises(ValueError, match="low_level='pid': expected one of"):
        ControllerEvalConfig(low_level="pid")


def write_episodes(run: Path, successes: list[bool], settings=("sigma2=3",)) -> Path:
    run.mkdir(parents=True)
    rows = [
        {
            "setting": setting,
            "map": "ag",
            "split": "unseen",
            "scene": 7,
            "episode": i,
            "success": float(s),
        }
        for setting in settings
        for i, s in enumerate(successes)
    ]
    (run / "episode_results.json").write_text(json.dumps(rows))
    return run


def test_compare_pairs_two_runs_episode_by_episode(tmp_path, capsys):
    from topovln.cli import main
    from topovln.evaluate.compare import compare_runs
    from topovln.evaluate.metrics import paired_sign_test

    a = write_episodes(tmp_path / "a", [True, False, False, True, False])
    b = write_episodes(tmp_path / "b", [True, True, True, False, True])
    (row,) = compare_runs(a, b)["cells"]
    assert (row["setting"], row["map"], row["split"]) == ("sigma2=3", "ag", "unseen")
    assert (row["episodes"], row["only_a"], row["only_b"]) == (5, 1, 3)
    assert (row["success_a"], row["success_b"]) == (0.4, 0.8)
    assert row["p_value"] == pytest.approx(0.625)  # 2 * P(X <= 1), X ~ Binomial(4, 1/2)
    assert paired_sign_test(3, 16) == pytest.approx(2 * (1 + 19 + 171 + 969) / 2**19)
    assert paired_sign_test(0, 0) == 1.0
    assert main(["compare", str(a), str(b)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["total"] == {k: row[k] for k in out["total"]}
    assert "agent_a" not in out
    short = write_episodes(tmp_path / "c", [True, False])
    with pytest.raises(ValueError, match="hold different episodes in the cells both have .3 only"):
        compare_runs(a, short)
    # A setting only one run has is left out of the pairing and listed.
    both = write_episodes(tmp_path / "d", [False] * 5, settings=("unbiased", "sigma2=3"))
    out = compare_runs(both, b)
    assert [c["setting"] for c in out["cells"]] == ["sigma2=3"]
    assert out["total"]["episodes"] == 5 and out["total"]["only_b"] == 4
    assert out["only_in_a"] == [{"setting": "unbiased", "map": "ag", "split": "unseen"}]
    assert "only_in_b" not in out and "only_in_a" not in compare_runs(a, b)
    other = write_episodes(tmp_path / "e", [True] * 5, settings=("sigma2=5",))
    with pytest.raises(ValueError, match="share no cell .setting, map, split"):
        compare_runs(a, other)
    with pytest.raises(FileNotFoundError, match="episode_results.json: no such file"):
        compare_runs(a, tmp_path)
    with pytest.raises(ValueError, match="a controller_eval run has one agent"):
        compare_runs(a, b, agent_a="CMTP + Learned")
