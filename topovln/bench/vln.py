"""``topovln bench vln``: what bounds the VLN evaluation, measured in one run.

On ``--data``'s val_unseen split (AG maps, the cpu controller's 32 x 96 panoramas), through a
``ParallelEnv`` of 2 ``VLNEnv`` workers as ``vln_eval`` runs it:

- ``env_steps_per_s``: env steps/s under random FORWARD / TURN actions (no policy);
- ``policy_ms_per_step``: one forward of the agent (shortest-path plan + the learned controller
  of ``--controller``) on the batch of 2, in this process with ``--threads`` torch threads;
- ``agent_steps_per_s``: env steps/s of the whole loop, policy and ``step_and_maybe_reset``;
- ``agent_over_env``: their ratio (1 would mean the policy costs nothing);
- ``agent_keeping_outputs_steps_per_s``: the same loop when the policy's transient outputs
  (plan panoramas, C_high's logits) travel to the workers with the action, as they did before
  ``vln_eval`` dropped them (``topovln.envs.rollout.transient_keys``);
- ``agent_in_workers_steps_per_s``: env steps/s when each of the 2 workers runs its own copy
  of the agent beside its env instead (``vln_eval``'s ``inference: workers``, a
  ``MultiSyncCollector``, transient outputs dropped in the worker; one torch thread a worker),
  after a first batch for start-up;
- ``in_workers_over_driver``: its ratio to ``agent_steps_per_s``.
"""

from __future__ import annotations

import math
import time

import torch

from topovln import keys
from topovln.data.files import load_vocab
from topovln.envs.rollout import env_inputs, transient_keys
from topovln.evaluate.vln import (
    COLLECTOR_FRAMES_PER_WORKER,
    AgentEntry,
    EnvNeeds,
    RemoteAgent,
    VLNEvalConfig,
    agent_bank,
    agent_collector,
    build_agent,
    collector_batches,
    env_config,
    make_env,
)
from topovln.policies.registry import AgentContext, ControllerSpec, PlannerSpec
from topovln.policies.vln import build_vln_policy
from topovln.sim import Action
from topovln.train.dataset import open_dataset

WORKERS = 2


def bench_vln(
    data: str = "data/topovln-cpu",
    maps_cache: str = "cache/maps",
    controller: str = "models/controller/cpu.pt",
    steps: int = 200,
    threads: int = 1,
    seed: int = 0,
) -> dict:
    """The figures listed in the module docstring, as a JSON-ready dict."""
    torch.set_num_threads(threads)
    source = open_dataset(data, maps_cache)
    vocab = load_vocab(data)
    config = VLNEvalConfig(dataset=data, maps_cache=maps_cache, workers=WORKERS)
    entry = AgentEntry(PlannerSpec("shortest_path"), ControllerSpec("learned", controller))
    context = AgentContext("ag", config.max_plan_nodes, vocab)
    agent = build_agent(entry, context)
    needs = EnvNeeds.of(agent)
    scenes = sorted({ep.scene_id for ep in source.episodes("val_unseen")})
    env_cfg = env_config(config, needs, "ag", "val_unseen", ())
    env = make_env(env_cfg, source.config, WORKERS, "parallel")
    bank = agent_bank(source, agent, "ag", scenes, env_cfg)
    policy = build_vln_policy(agent.planner.module, agent.controller.module, bank)
    gen = torch.Generator().manual_seed(seed)
    moves = torch.tensor([Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT])
    try:
        with torch.no_grad():
            td = env.reset()
            for _ in range(10):  # warm-up: worker start, shader compilation, first renders
                td.set(keys.ACTION, moves[torch.randint(3, (WORKERS,), generator=gen)])
                _, td = env.step_and_maybe_reset(td)
            t0 = time.perf_counter()
            for _ in range(steps):
                td.set(keys.ACTION, moves[torch.randint(3, (WORKERS,), generator=gen)])
                _, td = env.step_and_maybe_reset(td)
            env_rate = steps * WORKERS / (time.perf_counter() - t0)

            inputs = env_inputs(env)
            transient = transient_keys(policy, inputs)
            rates = {}
            for name, drop in (("agent", transient), ("agent_keeping_outputs", [])):
                td = env.reset()
                policy_s = 0.0
                t0 = time.perf_counter()
                for _ in range(steps):
                    t1 = time.perf_counter()
                    td = policy(td)
                    policy_s += time.perf_counter() - t1
                    _, td = env.step_and_maybe_reset(td.exclude(*drop))
                rates[name] = steps * WORKERS / (time.perf_counter() - t0)
                if name == "agent":
                    policy_ms = 1e3 * policy_s / steps
    finally:
        env.close()
    remote = RemoteAgent(config, source.config, entry, context, env_cfg, scenes, None, inputs)
    in_workers = in_workers_steps_per_s(remote, math.ceil(steps / COLLECTOR_FRAMES_PER_WORKER))
    return {
        "dataset": data,
        "workers": WORKERS,
        "torch_threads": threads,
        "pano": list(needs.pano_size or ()),
        "env_steps_per_s": round(env_rate, 2),
        "policy_ms_per_step": round(policy_ms, 2),
        "agent_steps_per_s": round(rates["agent"], 2),
        "agent_over_env": round(rates["agent"] / env_rate, 3),
        "agent_keeping_outputs_steps_per_s": round(rates["agent_keeping_outputs"], 2),
        "agent_in_workers_steps_per_s": round(in_workers, 2),
        "in_workers_over_driver": round(in_workers / rates["agent"], 3),
    }


def in_workers_steps_per_s(agent: RemoteAgent, batches: int) -> float:
    """Env steps/s of ``batches`` collector batches, each worker running its agent copy."""
    collector = agent_collector(agent, WORKERS)
    try:
        stream = collector_batches(collector)
        next(stream)  # start-up: worker processes, shaders, the agent's panorama bank
        t0 = time.perf_counter()
        frames = sum(next(stream).numel() for _ in range(batches))
        return frames / (time.perf_counter() - t0)
    finally:
        collector.shutdown()
