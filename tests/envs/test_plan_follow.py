"""PlanFollowEnv: task sampling, carried controller state, expert labels, metrics, specs.

One small generated house (seed 3, four rooms) with tiny panoramas; its maps are built once per
test session into pytest's temporary folder (shared with the other plan-following tests).
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np
import pytest
import torch
from torchrl.envs import ParallelEnv
from torchrl.envs.utils import check_env_specs

from topovln import keys
from topovln.envs import NavEnvConfig
from topovln.envs.plan_follow import (
    EXPERT_K,
    EXPERT_SUBGOAL,
    TASK_KIND,
    TASK_PLAN_NODES,
    TASK_PLAN_POSITIONS,
    TASKS,
    PlanFollowConfig,
    PlanFollowEnv,
    metric_key,
)
from topovln.expert import path_length
from topovln.maps import ExplorationConfig, MapsConfig
from topovln.sim import Action, PanoramaConfig, SimConfig
from topovln.world.geometry import TURN_RAD

SCENE = 3


@pytest.fixture(scope="session")
def plan_config(tmp_path_factory) -> PlanFollowConfig:
    maps_dir = tmp_path_factory.getbasetemp() / "plan-follow-maps"
    return PlanFollowConfig(
        nav=NavEnvConfig(sim=SimConfig(pano=PanoramaConfig(height=16, width=48)), max_steps=150),
        map_pano=PanoramaConfig(height=32, width=96),
        maps_dir=str(maps_dir),
        maps=MapsConfig(
            exploration=ExplorationConfig(n_trajectories=4, waypoints_per_trajectory=3)
        ),
        min_hops=1,
    )


@pytest.fixture(scope="module")
def env(plan_config):
    env = PlanFollowEnv(scene_seed=SCENE, config=plan_config, seed=0)
    yield env
    env.close()


def only(config: PlanFollowConfig, task: str) -> PlanFollowConfig:
    return replace(config, task_probs=tuple(float(t == task) for t in TASKS))


def expert_policy(td):
    """The privileged expert: its action and its localisation (k = first node not reached)."""
    td[keys.ACTION] = td[keys.EXPERT_ACTION].clone()
    td[keys.PLAN_K] = td[EXPERT_K].clone()
    return td


def test_specs_alone_and_in_a_parallel_env(env, plan_config):
    check_env_specs(env, seed=0)
    makers = [
        functools.partial(PlanFollowEnv, scene_seed=SCENE, config=plan_config, seed=s)
        for s in (1, 2)
    ]
    penv = ParallelEnv(2, makers)
    try:
        check_env_specs(penv, seed=0)
        td = penv.reset()
        assert td[keys.PLAN_PANO].shape == (2, 12, 16, 48, 4)
        assert td[keys.PLAN_K].squeeze(-1).tolist() == [1, 1]
    finally:
        penv.close()


@pytest.mark.parametrize("task", ["ag", "predefined"])
def test_map_plans_follow_graph_paths(env, plan_config, task):
    env.task_config = only(plan_config, task)
    topo, graph = env.maps[task], env.maps[task].graph()
    for _ in range(5):
        td = env.reset()
        length = td[keys.PLAN_LENGTH].item()
        nodes = td[TASK_PLAN_NODES][:length].tolist()
        assert 2 <= length <= 12 and td[TASK_KIND].item() == TASKS.index(task)
        assert all(graph.has_edge(a, b) for a, b in zip(nodes[:-1], nodes[1:], strict=True))
        assert td[TASK_PLAN_NODES][length:].eq(-1).all()
        np.testing.assert_allclose(
            td[TASK_PLAN_POSITIONS][:length].numpy(), topo.positions[nodes], atol=1e-5
        )
        # One map store: node panoramas are stored at map_pano's size, resized to the env's.
        size = (plan_config.nav.sim.pano.height, plan_config.nav.sim.pano.width)
        pano = topo.node_pano(plan_config.depth_scale, size)[nodes]
        torch.testing.assert_close(td[keys.PLAN_PANO][:length], torch.from_numpy(pano))
        assert td[keys.PLAN_PANO][length:].eq(0).all()
        start = td[keys.STATE_POSITION].double().numpy()
        assert np.linalg.norm(start - topo.positions[nodes[0]]) <= 0.3
        steps = td[keys.STATE_HEADING].item() / TURN_RAD
        assert abs(steps - round(steps)) < 1e-5
        assert td[keys.PLAN_K].item() == 1 and td[keys.CTRL_PHI_PREV].item() == -1
        assert td[keys.CTRL_BUMPS].shape == (24,) and not td[keys.CTRL_BUMPS].any()
        assert td[keys.CTRL_WALKED].shape == (1,) and td[keys.CTRL_WALKED].item() == 0


def test_point_goals_are_within_five_metres(env, plan_config):
    env.task_config = only(plan_config, "pointgoal")
    for _ in range(5):
        td = env.reset()
        assert td[keys.PLAN_LENGTH].item() == 2 and td[TASK_PLAN_NODES].eq(-1).all()
        start, goal = td[TASK_PLAN_POSITIONS][:2].double().numpy()
        distance = env.grid.geodesic_distance(start, goal)
        assert plan_config.pointgoal_min - 0.1 <= distance <= 5.0
        assert td[metric_key("shortest_path")].item() == pytest.approx(distance, abs=1e-4)
        # The start panorama is the observation itself (same render), normalised.
        obs = torch.cat([td[keys.OBS_RGB].float() / 255, td[keys.OBS_DEPTH] / 15.0], dim=-1)
        torch.testing.assert_close(td[keys.PLAN_PANO][0], obs)


def test_same_seed_same_tasks(plan_config):
    def tasks(seed):
        env = PlanFollowEnv(scene_seed=SCENE, config=plan_config, seed=seed)
        out = [env.reset()[TASK_PLAN_POSITIONS].clone() for _ in range(4)]
        env.close()
        return torch.stack(out)

    assert torch.equal(tasks(5), tasks(5))
    assert not torch.equal(tasks(5), tasks(6))


def test_expert_labels_point_along_the_expert_path(env, plan_config):
    env.task_config = only(plan_config, "predefined")
    td = env.reset()
    pos = td[keys.STATE_POSITION].double().numpy()
    subgoal = td[TASK_PLAN_POSITIONS][1].double().numpy()
    path = env.planner.shortest_path(pos, subgoal)
    rho = td[keys.EXPERT_RHO].item()
    assert rho == pytest.approx(min(1.0, path_length(path)), abs=1e-4)
    # The waypoint is on the path, rho metres along it: its sector is the label.
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0], np.cumsum(seg)])
    i = min(int(np.searchsorted(cum, rho, side="right")) - 1, len(seg) - 1)
    wp = path[i] + (rho - cum[i]) / seg[i] * (path[i + 1] - path[i])
    yaw = math.atan2(*(wp - pos)[::-1])
    assert td[keys.EXPERT_PHI].item() == round(math.degrees(yaw) / 15) % 24
    assert td[EXPERT_SUBGOAL].item() == 1


@pytest.mark.parametrize("task", TASKS)
def test_the_expert_follows_plans_to_success(env, plan_config, task):
    env.task_config = only(plan_config, task)
    for _ in range(2):
        traj = env.rollout(150, expert_policy)
        last = traj[-1]
        length = last[keys.PLAN_LENGTH].item()
        assert last["next", keys.DONE].item() and last[keys.ACTION].item() == Action.STOP
        assert last["next"][metric_key("success")].item() == 1.0
        assert last["next"][metric_key("distance_to_goal")].item() <= 1.0
        assert last["next"][metric_key("nodes_reached")].item() >= length - 2
        assert last["next"][metric_key("steps")].item() == len(traj)
        assert (traj[keys.EXPERT_RHO] <= 1.0 + 1e-5).all()
        # Labels refer to the carried k; frames of a finished plan have no label.
        k = traj[keys.PLAN_K].squeeze(-1)
        assert torch.equal(traj[EXPERT_SUBGOAL][1:], k[:-1])
        assert (traj[keys.EXPERT_PHI][traj[EXPERT_SUBGOAL] >= length] == -1).all()


def test_carries_the_controller_state_and_checks_it(env, plan_config):
    env.task_config = only(plan_config, "ag")
    td = env.reset()
    td[keys.ACTION] = torch.tensor(Action.TURN_LEFT)
    td[keys.PLAN_K] = torch.tensor([2])
    td[keys.CTRL_PHI_PREV] = torch.tensor([7])
    bumps = torch.zeros(24, dtype=torch.int64)
    bumps[3] = 4
    td[keys.CTRL_BUMPS] = bumps
    out = env.step(td)["next"]
    assert out[keys.PLAN_K].item() == 2 and out[keys.CTRL_PHI_PREV].item() == 7
    assert torch.equal(out[keys.CTRL_BUMPS], bumps)
    assert out[EXPERT_SUBGOAL].item() == 2
    assert out[metric_key("premature_advances")].item() >= 0
    td = env.reset()
    td[keys.ACTION] = torch.tensor(Action.FORWARD)
    td[keys.PLAN_K] = torch.tensor([0])
    with pytest.raises(ValueError, match=r"\('plan', 'k'\)=0 must be in 1\.\."):
        env.step(td)


def test_turn_reversals_count_as_oscillations(env, plan_config):
    env.task_config = only(plan_config, "ag")
    td = env.reset()
    for action in (Action.TURN_LEFT, Action.TURN_RIGHT, Action.TURN_RIGHT, Action.TURN_LEFT):
        td[keys.ACTION] = torch.tensor(action)
        td = env.step(td)["next"]
    assert td[metric_key("oscillations")].item() == 2
    assert td[metric_key("path_length")].item() == 0 and td[metric_key("steps")].item() == 4
    # Forward, about-turn (12 x 15 degrees), forward: one reversal of travel direction.
    for action in [Action.FORWARD] + [Action.TURN_LEFT] * 12 + [Action.FORWARD]:
        td[keys.ACTION] = torch.tensor(action)
        td = env.step(td)["next"]
    assert td[metric_key("reversals")].item() == 1


def test_stop_far_from_the_goal_fails_and_counts_metrics(env, plan_config):
    env.task_config = only(plan_config, "predefined")
    td = env.reset()
    far = td[metric_key("distance_to_goal")].item() > 1.0
    td[keys.ACTION] = torch.tensor(Action.STOP)
    out = env.step(td)["next"]
    assert out[keys.TERMINATED].item() and out[keys.DONE].item()
    assert out[metric_key("steps")].item() == 1
    assert out[metric_key("success")].item() == float(not far)
    with pytest.raises(ValueError, match="task_probs"):
        PlanFollowConfig(task_probs=(0.5, 0.5, 0.5))


@pytest.mark.parametrize("preset", ["cpu", "paper"])
def test_the_controller_reads_the_planner_maps(preset):
    """One map store: the DAgger preset's plan-following envs read the dataset's maps (same
    folder, same cache key inputs) and resize their node panoramas on load."""
    from topovln.data.config import DatasetConfig
    from topovln.train.controller import DaggerConfig

    data = DatasetConfig.preset(preset).map_store()
    ctrl = DaggerConfig.preset(preset).env.map_store()
    assert (data.root, data.config, data._signature()) == (
        ctrl.root,
        ctrl.config,
        ctrl._signature(),
    )
