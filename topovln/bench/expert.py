"""``topovln bench expert``: how reliably and how fast the expert follower reaches far goals."""

from __future__ import annotations

import time

import numpy as np

from topovln.expert import ExpertFollower, ExpertPlanner
from topovln.sim.kinematics import Action, AgentState, step_agent
from topovln.world import NavGrid, generate_house
from topovln.world.geometry import N_SECTORS


def bench_expert(
    scene_seed: int = 0,
    preset: str = "cpu",
    seed: int = 0,
    houses: int = 10,
    trials_per_house: int = 20,
    min_distance: float = 5.0,
    tolerance: float = 0.5,
    max_steps: int = 500,
) -> dict:
    """Drive the follower to random goals at least ``min_distance`` m (geodesic) away in
    ``houses`` houses from ``scene_seed`` on; success = stopping within ``tolerance`` m. Also
    times one geodesic distance field (what every shortest path and metric starts from) per
    house."""
    rng = np.random.default_rng(seed)
    errors, steps, elapsed, field_s = [], 0, 0.0, []
    for h in range(houses):
        grid = NavGrid.from_house(generate_house(scene_seed + h))
        source = grid.sample_navigable(rng, 1)[0]
        start = time.perf_counter()
        grid.distance_field(source)
        field_s.append(time.perf_counter() - start)
        follower = ExpertFollower(ExpertPlanner(grid))
        done = 0
        while done < trials_per_house:
            a, b = grid.sample_navigable(rng, 2)
            if grid.geodesic_distance(a, b) < min_distance:
                continue
            state = AgentState.from_steps(a[0], a[1], int(rng.integers(N_SECTORS)))
            start = time.perf_counter()
            for _ in range(max_steps):
                action = follower.act(state.position, state.heading, b)
                if action == Action.STOP:
                    break
                state, _ = step_agent(state, action, grid)
                steps += 1
            elapsed += time.perf_counter() - start
            errors.append(float(np.linalg.norm(state.position - b)))
            done += 1
    errors = np.array(errors)
    return {
        "trials": len(errors),
        "houses": houses,
        "first_scene_seed": scene_seed,
        "min_goal_distance_m": min_distance,
        "tolerance_m": tolerance,
        "success_rate": float((errors <= tolerance).mean()),
        "final_error_m_mean": round(float(errors.mean()), 4),
        "final_error_m_max": round(float(errors.max()), 4),
        "expert_steps_per_s": round(steps / elapsed, 1),
        "distance_field_ms_mean": round(1000 * float(np.mean(field_s)), 2),
        "distance_field_ms_max": round(1000 * float(np.max(field_s)), 2),
    }
