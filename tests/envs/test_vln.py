"""VLNEnv on the tiny real dataset: specs alone and in ParallelEnv(2), episode loading, carried
plan state, and eval sampling that runs every episode exactly once across workers."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import pytest
import torch
from torchrl.envs import ParallelEnv, SerialEnv
from torchrl.envs.utils import check_env_specs

from topovln import keys
from topovln.data.files import load_split
from topovln.data.source import DatasetMaps
from topovln.envs import NavEnvConfig
from topovln.envs.vln import ACTION_EXPERT, VLNEnv, VLNEnvConfig, episodes_of_worker
from topovln.language.vocab import Vocab
from topovln.sim import PanoramaConfig, SimConfig


def env_config(setup, **overrides) -> VLNEnvConfig:
    h, w = setup["pano"]
    nav = NavEnvConfig(sim=SimConfig(pano=PanoramaConfig(height=h, width=w), sliding=True))
    base = dict(
        nav=nav,
        dataset=str(setup["data"]),
        maps_cache=setup["maps"],
        split="val_unseen",
        map_kind="ag",
        feature_digest=setup["digest"],
        feature_dir=setup["feat"],
    )
    return VLNEnvConfig(**{**base, **overrides})


@pytest.fixture(scope="module")
def env(vln_setup):
    env = VLNEnv(env_config(vln_setup), vln_setup["config"])
    yield env
    env.close()


def test_specs_pass_alone_for_both_map_kinds(vln_setup, env):
    """(In a ParallelEnv: test_exactly_once_across_two_parallel_workers.)"""
    check_env_specs(env)
    predefined = VLNEnv(env_config(vln_setup, map_kind="predefined"), vln_setup["config"])
    try:
        check_env_specs(predefined)
    finally:
        predefined.close()


def test_reset_loads_the_episode_its_map_and_an_empty_plan(vln_setup, env):
    td = env.reset()
    ep = env.episode
    assert td[keys.EPISODE_ID].item() == ep.episode_id
    np.testing.assert_allclose(td[keys.STATE_POSITION].numpy(), ep.start_position, atol=1e-5)
    assert td[keys.PLAN_START].item() == ep.node_path("ag")[0]
    assert td[keys.PLAN_LENGTH].item() == 0 and td[keys.PLAN_K].item() == 1
    n = env.maps_of(ep.scene_id).num_nodes
    assert td[keys.MAP_NODE_MASK].sum().item() == n
    assert keys.MAP_NODE_PANO not in td.keys(True)  # a policy reads them from a bank by map id
    assert td[keys.MAP_ID].item() == env.source.map_id(ep.scene_id)
    tokens = [t for t in ep.instruction_tokens if t]
    assert td[keys.INSTR_MASK].sum().item() == len(tokens)
    gt = td[keys.TASK_GT_NODES]
    assert gt[gt >= 0].tolist() == list(ep.node_path("ag"))


def test_start_frame_edges_are_read_from_each_episodes_start_heading(vln_setup, env):
    td = env.reset()
    topo = env.maps_of(env.episode.scene_id)
    assert td[keys.MAP_EDGE_CAT][: len(topo.edges)].tolist() == topo.edge_cat.tolist()
    turned = VLNEnv(
        env_config(vln_setup, edge_frame="start", map_kind="predefined"), vln_setup["config"]
    )
    try:
        first = turned.episodes[0]
        other = next(ep for ep in turned.episodes if ep.start_heading != first.start_heading)
        turned.close()
        ids = (first.episode_id, other.episode_id)
        config = env_config(vln_setup, edge_frame="start", map_kind="predefined", episode_ids=ids)
        turned = VLNEnv(config, vln_setup["config"])
        check_env_specs(turned)
        seen = set()
        for _ in range(2):  # the two episodes in turn
            td = turned.reset()
            ep, topo = turned.episode, turned.maps_of(turned.episode.scene_id)
            seen.add(ep.episode_id)
            e = len(topo.edges)
            cats = topo.edge_categories(ep.start_heading)
            assert td[keys.MAP_EDGE_CAT][:e].tolist() == cats.tolist()
            assert (td[keys.MAP_EDGE_CAT][e:] == 0).all()
        assert seen == set(ids)
        assert not np.array_equal(  # the same house's map, read from two headings
            topo.edge_categories(first.start_heading), topo.edge_categories(other.start_heading)
        )
    finally:
        turned.close()
    with pytest.raises(ValueError, match="edge_frame='agent'"):
        env_config(vln_setup, edge_frame="agent")


def test_the_env_carries_the_plan_and_executes_the_expert_action(env):
    td = env.reset()
    path = td[keys.TASK_GT_NODES]
    td[keys.PLAN_NODES] = path
    td[keys.PLAN_LENGTH] = (path >= 0).sum().reshape(1)
    td[keys.ACTION] = torch.tensor(ACTION_EXPERT)
    assert td[keys.CTRL_PHI_PREV].item() == -1 and not td[keys.CTRL_BUMPS].any()
    td[keys.CTRL_PHI_PREV] = torch.tensor([5])
    td[keys.CTRL_BUMPS] = torch.arange(24)
    out = env.step(td)["next"]
    assert out[keys.CTRL_PHI_PREV].item() == 5 and torch.equal(
        out[keys.CTRL_BUMPS], torch.arange(24)
    )
    assert torch.equal(out[keys.PLAN_NODES], path)
    assert out[keys.PLAN_LENGTH].item() == (path >= 0).sum().item()
    assert out[keys.metric("steps")].item() == 1


def test_the_expert_action_needs_a_plan(env):
    td = env.reset()
    td[keys.ACTION] = torch.tensor(ACTION_EXPERT)
    with pytest.raises(ValueError, match="needs a plan"):
        env.step(td)


def test_unknown_episode_ids_are_an_error(vln_setup):
    with pytest.raises(ValueError, match=r"episode ids \[987654\] are not in split"):
        VLNEnv(env_config(vln_setup, episode_ids=(987654,)), vln_setup["config"])


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_eval_shares_cover_every_episode_once(vln_setup, workers):
    cfg = env_config(vln_setup)
    envs = [VLNEnv(cfg, vln_setup["config"], worker=w, workers=workers) for w in range(workers)]
    n = envs[0].num_episodes()  # the split's episodes with a node path in this map kind
    assert n >= 3
    seen = []
    for w, env in enumerate(envs):
        for _ in range(episodes_of_worker(n, w, workers)):
            env.reset()
            seen.append(env.episode.episode_id)
        env.close()
    assert sorted(seen) == sorted(ep.episode_id for ep in envs[0].episodes)


def test_exactly_once_across_two_parallel_workers(vln_setup):
    from topovln.envs.rollout import call_workers, rollout_episodes
    from topovln.policies.registry import (
        AgentContext,
        ControllerSpec,
        PlannerSpec,
        build_controller_component,
        build_planner_component,
    )
    from topovln.policies.vln import build_vln_policy

    cfg = env_config(vln_setup, feature_digest=None)
    ctx = AgentContext("ag", cfg.max_plan_nodes, Vocab(("<pad>", "<unk>")))
    source = DatasetMaps(vln_setup["data"], vln_setup["config"], vln_setup["maps"])
    scenes = {ep.scene_id for ep in source.episodes("val_unseen")}
    policy = build_vln_policy(
        build_planner_component(PlannerSpec("shortest_path"), ctx).module,
        build_controller_component(ControllerSpec("expert"), ctx).module,
        source.panorama_bank(scenes, "ag", 15.0, vln_setup["pano"]),
    )
    makers = [
        functools.partial(VLNEnv, cfg, vln_setup["config"], worker=w, workers=2) for w in (0, 1)
    ]
    env = ParallelEnv(2, makers)
    try:
        check_env_specs(env)
        call_workers(env, "restart_episodes")  # the spec check ran episodes
        n = call_workers(env, "num_episodes")[0]
        runs = rollout_episodes(env, policy, [episodes_of_worker(n, w, 2) for w in (0, 1)])
    finally:
        env.close()
    ids = [r.episode_id for r in runs]
    assert len(ids) == len(set(ids)) == n
    kept = [
        ep.episode_id
        for ep in load_split(vln_setup["data"], "val_unseen")
        if ep.node_path("ag") is not None and len(ep.node_path("ag")) <= cfg.max_plan_nodes
    ]
    assert sorted(ids) == sorted(kept)
    assert all(r.stopped for r in runs)
    # The collector path (what Ray actors run; here the local workers): each worker builds the
    # env and the agent from the recipe's entry, and the runs are the same.
    from topovln.evaluate.vln import AgentEntry, RemoteAgent, VLNEvalConfig, collector_runs

    entry = AgentEntry(PlannerSpec("shortest_path"), ControllerSpec("expert"))
    recipe = VLNEvalConfig(dataset=str(vln_setup["data"]), maps_cache=vln_setup["maps"])
    remote = RemoteAgent(recipe, vln_setup["config"], entry, ctx, cfg, sorted(scenes))
    shares = [episodes_of_worker(n, w, 2) for w in (0, 1)]
    collected = {r.episode_id: r for r in collector_runs(remote, shares)}
    assert sorted(collected) == sorted(ids)
    for r in runs:
        c = collected[r.episode_id]
        np.testing.assert_array_equal(c.positions, r.positions)
        assert (c.stopped, c.plan, c.collisions, c.success) == (
            r.stopped,
            r.plan,
            r.collisions,
            r.success,
        )


def test_a_serial_env_works_too(vln_setup):
    cfg = env_config(vln_setup)
    env = SerialEnv(1, [functools.partial(VLNEnv, cfg, vln_setup["config"])])
    try:
        td = env.reset()
        assert td[keys.MAP_NODE_FEAT].shape[0] == 1
    finally:
        env.close()


def test_expert_labels_lead_to_the_goal(vln_setup):
    """With labels on, ("expert", "action") is the shortest-path follower's towards the goal:
    executing it ends the episode by STOP within the goal radius."""
    env = VLNEnv(env_config(vln_setup, feature_digest=None, labels=True), vln_setup["config"])
    try:
        check_env_specs(env)
        td = env.reset()
        for _ in range(env.vln_config.nav.max_steps):
            td = env.step(td.set(keys.ACTION, td[keys.EXPERT_ACTION]))["next"]
            if td[keys.DONE].item():
                break
        assert td[keys.TERMINATED].item() and td[keys.REWARD].item() == 1.0
    finally:
        env.close()


def test_an_end_to_end_state_is_carried_and_reset_across_workers(vln_setup, make_tiny_e2e_config):
    from torchrl.envs import TransformedEnv

    from topovln.data.files import load_vocab
    from topovln.modules.e2e import build_e2e_model
    from topovln.policies.e2e import build_e2e_policy, e2e_state_primer

    ecfg = make_tiny_e2e_config(len(load_vocab(vln_setup["data"]).words))
    cfg = env_config(vln_setup, feature_digest=None)
    cfg = replace(cfg, nav=replace(cfg.nav, max_steps=5))  # episodes end within the test
    makers = [
        functools.partial(VLNEnv, cfg, vln_setup["config"], worker=w, workers=2) for w in (0, 1)
    ]
    env = TransformedEnv(ParallelEnv(2, makers), e2e_state_primer(ecfg))
    try:
        check_env_specs(env)
        policy = build_e2e_policy(ecfg, build_e2e_model(ecfg).eval())
        td = env.reset()
        assert (td[keys.E2E_STATE] == 0).all() and (td[keys.E2E_PREV_ACTION] == -1).all()
        with torch.no_grad():
            for _ in range(5):
                td, td_next = env.step_and_maybe_reset(policy(td))
                done = td["next", keys.DONE].reshape(-1)
                carried = td_next[keys.E2E_STATE].flatten(1).abs().sum(-1) > 0
                # Carried where the episode goes on, zeros and -1 where it was reset.
                assert torch.equal(carried, ~done)
                assert torch.equal(td_next[keys.E2E_PREV_ACTION].reshape(-1) == -1, done)
                td = td_next
    finally:
        env.close()
