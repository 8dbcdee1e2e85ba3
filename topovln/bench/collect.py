"""``topovln bench collect``: DAgger collection frames/s on the local backend and on Ray, at 1
and 2 collector workers, all measured in one run on the preset's sizes.

Every configuration runs the controller's real collection policy (C_high + DAgger mixing at
beta 0.5, fresh weights shipped with ``send_weights``) in ``PlanFollowEnv`` with
expert labels, ``envs_per_worker`` envs a worker, through ``open_collector`` (the
``collector.backend`` of the DAgger recipes). The first batch (process or actor start, shader
compilation, first resets) is timed apart as ``startup_s``. Ray is started here with as many
CPUs as the machine has, no dashboard, and shut down at the end; ``ray_over_local_<n>w`` is
Ray's frames/s over the local backend's at ``n`` workers, ``speedup_2w_<backend>`` the 2-worker
rate over the 1-worker one.
"""

from __future__ import annotations

import os
import time

from topovln.bench.controller import at_workers, collection_setup
from topovln.collectors import CollectorBackend, next_batch, send_weights
from topovln.train.collection import make_collector
from topovln.train.controller import DaggerConfig


def bench_collect(scene_seed: int = 0, preset: str = "cpu", seed: int = 0, batches: int = 4):
    """Frames/s of local and Ray collection at 1 and 2 workers (one JSON-ready dict)."""
    import ray  # the distributed extra: pip install -e ".[distributed]"

    base, policy = collection_setup(preset, scene_seed, seed)
    cpus = os.cpu_count() or 1
    out: dict = {
        "preset": preset,
        "scene_seed": scene_seed,
        "pano": [base.controller.pano_height, base.controller.pano_width],
        "envs_per_worker": base.envs_per_worker,
        "frames_per_batch_per_worker": base.frames_per_batch // 2,
        "batches": batches,
        "cpus": cpus,
    }
    ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
    try:
        for backend in ("local", "ray"):
            for workers in (1, 2):
                cfg = at_workers(
                    base, workers, scene_seed, collector=CollectorBackend(backend=backend)
                )
                startup, fps = _rate(cfg, policy, seed, batches)
                out[f"startup_s_{backend}_{workers}w"] = startup
                out[f"collect_fps_{backend}_{workers}w"] = fps
    finally:
        ray.shutdown()
    for workers in (1, 2):
        local, on_ray = out[f"collect_fps_local_{workers}w"], out[f"collect_fps_ray_{workers}w"]
        out[f"ray_over_local_{workers}w"] = round(on_ray / local, 3)
    for backend in ("local", "ray"):
        one, two = out[f"collect_fps_{backend}_1w"], out[f"collect_fps_{backend}_2w"]
        out[f"speedup_2w_{backend}"] = round(two / one, 3)
    return out


def _rate(cfg: DaggerConfig, policy, seed: int, batches: int) -> tuple[float, float]:
    """(first batch seconds, frames/s of the next ``batches``) of one collector."""
    t0 = time.perf_counter()
    collector = make_collector(cfg, policy, [seed + w for w in range(cfg.workers)])
    try:
        send_weights(collector, policy)
        it = iter(collector)
        next_batch(it)
        startup = time.perf_counter() - t0
        n, t0 = 0, time.perf_counter()
        for _ in range(batches):
            n += next_batch(it).numel()
        return round(startup, 2), round(n / (time.perf_counter() - t0), 2)
    finally:
        collector.shutdown()
