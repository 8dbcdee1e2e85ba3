"""``topovln bench maps``: time to build one house's maps, phase by phase."""

from __future__ import annotations

import time

import numpy as np

from topovln.expert import ExpertFollower, ExpertPlanner
from topovln.jobs.maps import MapsJobConfig
from topovln.maps import build_maps
from topovln.maps.stats import map_stats
from topovln.sim import Simulator
from topovln.world import NavGrid, generate_house, scene_id


def bench_maps(scene_seed: int = 0, preset: str = "cpu", seed: int = 0) -> dict:
    cfg = MapsJobConfig.preset(preset)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    house = generate_house(scene_seed)
    grid = NavGrid.from_scene(house)
    timings["house_and_grid"] = time.perf_counter() - start
    t = time.perf_counter()
    sim = Simulator(house, cfg.sim, grid)
    sim.render(grid.sample_navigable(np.random.default_rng(0), 1)[0])
    timings["simulator_start"] = time.perf_counter() - t  # scene build + shader compilation
    maps, _ = build_maps(house, sim, grid, cfg.maps, seed, scene_id(scene_seed), timings)
    t = time.perf_counter()
    follower = ExpertFollower(ExpertPlanner(grid))
    stats = {kind: map_stats(topo, grid, follower) for kind, topo in maps.items()}
    timings["stats"] = time.perf_counter() - t
    total = time.perf_counter() - start
    build = total - timings["stats"]
    return {
        "scene_seed": scene_seed,
        "preset": preset,
        "area_m2": round(house.area, 1),
        "build_s": round(build, 3),
        "total_s": round(total, 3),
        "phases_s": {k: round(v, 3) for k, v in sorted(timings.items(), key=lambda kv: -kv[1])},
        "dominant_phase": max(timings, key=timings.get),
        "nodes": {k: s["nodes"] for k, s in stats.items()},
        "renders": sim.renders,
    }
