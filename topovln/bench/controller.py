"""``topovln bench controller``: DAgger collection frames/s with 1 and 2 collector workers and
C_high training samples/s, all measured in one run on the preset's sizes, and what a sample
takes on disk.

Collection runs the real collection policy (controller + DAgger mixing at beta 0.5, fresh
C_high weights) in ``PlanFollowEnv`` with expert labels, through ``MultiSyncCollector``; the
first batch of each collector (process start, shader compilation, first resets) is timed
separately as ``startup_s``. ``collect_fps_offline_2w`` is the offline stage's collection (beta
1 and the expert's localisation, so C_high is not evaluated), ``offline_over_dagger_2w`` its
ratio to the 2-worker DAgger rate. Training runs ``ControllerLoss`` + AdamW on samples made from the
collected frames, at 1 and 2 torch threads (``train_speedup_2t``: what ``torch_threads: 2``
gives the learner, whose collector workers wait while it trains); ``sample_bytes`` is what one
of them takes in the replay buffer, ``stored_bytes_per_sample`` that plus its share of the plan
panoramas' table (rows written once each), ``inline_bytes_per_sample`` what it would take with
o_prev and o_k in the sample.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import replace
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import ReplayBuffer

from topovln.collectors import send_weights
from topovln.modules.controller import ControllerLoss, HighLevelController
from topovln.train.collection import build_collection_policy, make_collector
from topovln.train.controller import DaggerConfig
from topovln.train.panoramas import PanoramaTable
from topovln.train.samples import frames_to_samples, make_buffer, sample_inputs
from topovln.world import generate_house, scene_id

# Torch thread counts C_high's training rate is measured at.
TRAIN_THREADS = (1, 2)


def collection_setup(
    preset: str, scene_seed: int, seed: int, offline: bool = False
) -> tuple[DaggerConfig, nn.Module]:
    """The preset's DAgger config with house ``scene_seed``'s maps in the store, and the real
    collection policy over a fresh C_high at beta 0.5 with learned localisation (a DAgger
    iteration's) or, ``offline``, at beta 1 with the expert's (the offline stage's)."""
    base = DaggerConfig.preset(preset)
    base.env.map_store().get(generate_house(scene_seed), scene_id(scene_seed), base.env.maps_seed)
    c_high = HighLevelController(base.controller).eval()
    policy, mixing, localisation = build_collection_policy(base.controller, c_high, seed)
    mixing.set_beta(1.0 if offline else 0.5)
    localisation.set_enabled(offline)
    return base, policy


def at_workers(base: DaggerConfig, workers: int, scene_seed: int, **changes) -> DaggerConfig:
    """``base`` collecting in house ``scene_seed`` with ``workers`` workers, each stepping the
    frames a worker steps in the preset's 2-worker batch (so rates compare across counts)."""
    per_worker = base.frames_per_batch // 2
    return replace(
        base,
        workers=workers,
        train_scenes=(scene_seed,),
        frames_per_batch=per_worker * workers,
        **changes,
    )


def bench_controller(
    scene_seed: int = 0,
    preset: str = "cpu",
    seed: int = 0,
    batches: int = 4,
    train_steps: int = 30,
) -> dict:
    """Frames/s of 1- and 2-worker collection (a DAgger iteration's, and with 2 workers the
    offline stage's) and training samples/s (one JSON-ready dict)."""
    base, policy = collection_setup(preset, scene_seed, seed)
    out: dict = {
        "preset": preset,
        "scene_seed": scene_seed,
        "pano": [base.controller.pano_height, base.controller.pano_width],
        "envs_per_worker": base.envs_per_worker,
    }
    with tempfile.TemporaryDirectory() as tmp:
        table = PanoramaTable(Path(tmp) / "panoramas")
        samples = _collect(base, policy, scene_seed, seed, batches, table, out)
        out["collect_speedup_2w"] = round(out["collect_fps_2w"] / out["collect_fps_1w"], 3)
        out.update(_train_rate(base, samples, train_steps, table, Path(tmp) / "buffer"))
        _, offline = collection_setup(preset, scene_seed, seed, offline=True)
        expert = PanoramaTable(Path(tmp) / "offline")
        _collect(base, offline, scene_seed, seed, batches, expert, out, (2,), "offline_")
    out["offline_over_dagger_2w"] = round(out["collect_fps_offline_2w"] / out["collect_fps_2w"], 3)
    return out


def _collect(
    base: DaggerConfig,
    policy: nn.Module,
    scene_seed: int,
    seed: int,
    batches: int,
    table: PanoramaTable,
    out: dict,
    counts: tuple[int, ...] = (1, 2),
    name: str = "",
) -> TensorDictBase:
    """Collect with each count of workers (rates into ``out``, ``name`` in their keys); the
    samples of all."""
    frames = []
    for workers in counts:
        cfg = at_workers(base, workers, scene_seed)
        collector = make_collector(cfg, policy, [seed + w for w in range(workers)])
        try:
            send_weights(collector, policy)
            it = iter(collector)
            t0 = time.perf_counter()
            next(it)
            out[f"startup_s_{name}{workers}w"] = round(time.perf_counter() - t0, 2)
            n, t0 = 0, time.perf_counter()
            for _ in range(batches):
                batch = next(it)
                n += batch.numel()
                frames.append(frames_to_samples(batch, base.env.depth_scale, 0, table))
            out[f"collect_fps_{name}{workers}w"] = round(n / (time.perf_counter() - t0), 2)
        finally:
            collector.shutdown()
    return torch.cat(frames)


def _samples_per_s(cfg: DaggerConfig, buffer: ReplayBuffer, steps: int) -> float:
    """C_high training samples/s (ControllerLoss + AdamW) from fresh weights on ``buffer``."""
    torch.manual_seed(0)
    c_high = HighLevelController(cfg.controller)
    loss_fn = ControllerLoss(c_high, cfg.controller)
    optimiser = torch.optim.AdamW(c_high.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)

    def step() -> None:
        loss = loss_fn(*sample_inputs(buffer.sample()))["loss"]
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()

    step()  # warm-up
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return steps * buffer.batch_size / (time.perf_counter() - t0)


def _train_rate(
    cfg: DaggerConfig, samples: TensorDictBase, steps: int, table: PanoramaTable, path: Path
) -> dict:
    """C_high training samples/s at 1 and 2 torch threads and the storage figures of
    ``samples``."""
    buffer = make_buffer(
        path, len(samples), min(cfg.batch_size, len(samples)), transform=table.resolve
    )
    buffer.extend(samples)
    out: dict = {"train_batch_size": buffer.batch_size}
    threads = torch.get_num_threads()
    try:
        for n in TRAIN_THREADS:
            torch.set_num_threads(n)
            out[f"train_samples_per_s_{n}t"] = round(_samples_per_s(cfg, buffer, steps), 2)
    finally:
        torch.set_num_threads(threads)
    rates = [out[f"train_samples_per_s_{n}t"] for n in TRAIN_THREADS]
    out["train_speedup_2t"] = round(rates[1] / rates[0], 3)
    sample_bytes = int(samples[:1].bytes())
    inline = sample_bytes + 2 * table.row_bytes  # o_prev and o_k in every sample
    stored = sample_bytes + len(table) * table.row_bytes / len(samples)
    return {
        **out,
        "samples_collected": len(samples),
        "sample_bytes": sample_bytes,
        "panorama_rows": len(table),
        "stored_bytes_per_sample": round(stored, 1),
        "inline_bytes_per_sample": inline,
        "stored_over_inline": round(stored / inline, 3),
    }
