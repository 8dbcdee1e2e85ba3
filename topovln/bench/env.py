"""``topovln bench env``: raw renderer vs NavEnv (cache off / on) vs ParallelEnv(2)."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import torch

from topovln.envs import EnvPoolConfig, NavEnv, NavEnvConfig, make_batched_env
from topovln.sim import PanoramaConfig, SimConfig, Simulator
from topovln.world import NavGrid, generate_house


def _rate(n: int, seconds: float) -> float:
    return round(n / seconds, 2)


def _random_steps(env, steps: int, seed: int) -> float:
    """Steps/s of a uniformly random policy (resets on done included, as a collector would)."""
    gen = torch.Generator().manual_seed(seed)
    td = env.reset()
    n_actions = env.action_spec.space.n
    start = time.perf_counter()
    for _ in range(steps):
        td.set("action", torch.randint(n_actions, env.batch_size, generator=gen))
        _, td = env.step_and_maybe_reset(td)
    elapsed = time.perf_counter() - start
    return _rate(steps * max(1, env.batch_size.numel()), elapsed)


def bench_env(
    scene_seed: int = 0, renders: int = 200, steps: int = 400, preset: str = "cpu", seed: int = 0
) -> dict:
    pano = PanoramaConfig.preset(preset)
    nocache = NavEnvConfig(sim=SimConfig(pano=pano, cache_quantum=0.0))
    cached = NavEnvConfig(sim=replace(nocache.sim, cache_quantum=0.05))

    house = generate_house(scene_seed)
    grid = NavGrid.from_house(house)
    sim = Simulator(house, nocache.sim, grid)
    points = grid.sample_navigable(np.random.default_rng(seed), renders + 1)
    start = time.perf_counter()
    sim.rig.render(points[-1])  # a process's first picture sets up the renderer's pipelines
    first = time.perf_counter() - start
    start = time.perf_counter()
    for p in points[:-1]:
        sim.rig.render(p)
    render_rate = _rate(renders, time.perf_counter() - start)
    del sim

    out = {
        "preset": preset,
        "pano": [pano.height, pano.width],
        "scene_seed": scene_seed,
        "render_panos_per_s": render_rate,
        "first_picture_s": round(first, 3),  # in this process (the CLI's: its first picture)
    }
    for name, cfg in (("nocache", nocache), ("cache", cached)):
        env = NavEnv(scene_seed=scene_seed, config=cfg, seed=seed)
        _random_steps(env, 20, seed)  # warm-up: first renders
        out[f"navenv_steps_per_s_{name}"] = _random_steps(env, steps, seed)
        if name == "cache":
            out["cache_hit_rate"] = round(
                env.sim.cache.hits / max(1, env.sim.cache.hits + env.sim.cache.misses), 3
            )
        env.close()
    penv = make_batched_env(
        NavEnv, EnvPoolConfig(scene_seeds=(scene_seed,), workers=2), config=nocache, seed=seed
    )
    try:
        _random_steps(penv, 20, seed)
        out["parallel2_steps_per_s"] = _random_steps(penv, steps // 2, seed)
    finally:
        penv.close()
    out["nocache_over_render"] = round(out["navenv_steps_per_s_nocache"] / render_rate, 3)
    out["parallel2_over_nocache"] = round(
        out["parallel2_steps_per_s"] / out["navenv_steps_per_s_nocache"], 3
    )
    return out
