"""``topovln bench planner``: planner training throughput and decoding latency on a real map.

The AG map of house `scene_seed` (from the map store under cache/maps, built with SAPIEN the
first time) carries synthetic episodes: shortest node paths between random node pairs, 30-50
word instructions, random node features of the preset's width. Measured on this machine's CPU
with torch's current thread count:

- `<preset>`: teacher-forced training samples/s (forward, backward, AdamW step; batch 16) of
  CMTP and of the GNN baseline; milliseconds per greedy decoding step (CMTP-NS, which always
  decodes max_steps steps) for a batch of 16 and for a single episode; forward and backward
  milliseconds per training step.
- with preset "cpu", also the "paper" planner's forward / backward milliseconds per step for a
  few steps at batch 2 (on the CPU: expect seconds, not a GPU's milliseconds).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import torch

from topovln.data.config import DatasetConfig
from topovln.language.vocab import Vocab
from topovln.maps import MapsConfig, MapStore
from topovln.modules.planner import PlannerConfig, PlannerInputs, build_planner, param_groups
from topovln.sim import PanoramaConfig, SimConfig
from topovln.train.planner_data import MapTensors, PlannerData, episode_samples
from topovln.train.planner_synthetic import WORDS, synthetic_episodes
from topovln.world import NavGrid, generate_house, scene_id

BATCH = 16
PAPER_BATCH = 2


def _timed(fn: Callable[[], object], repeats: int) -> float:
    """Mean seconds per call after one warm-up call."""
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def _train_step_times(
    cfg: PlannerConfig, data: PlannerData, batch_size: int, steps: int, seed: int
) -> dict[str, float]:
    """Mean forward, backward and whole-step (with AdamW) milliseconds over `steps` steps."""
    model = build_planner(cfg, seed).train()
    opt = torch.optim.AdamW(param_groups(model, 0.01), lr=1e-4)
    batches = [b for _, b in data.batches(batch_size, np.random.default_rng(seed))]
    fwd = bwd = total = 0.0
    for i in range(steps + 1):  # step 0 warms up (allocations, first kernels)
        batch = batches[i % len(batches)]
        t0 = time.perf_counter()
        out = model.forward_teacher_forced(batch)
        t1 = time.perf_counter()
        opt.zero_grad()
        out.loss.backward()
        t2 = time.perf_counter()
        opt.step()
        t3 = time.perf_counter()
        if i:
            fwd, bwd, total = fwd + t1 - t0, bwd + t2 - t1, total + t3 - t0
    return {
        "forward_ms": 1e3 * fwd / steps,
        "backward_ms": 1e3 * bwd / steps,
        "step_ms": 1e3 * total / steps,
        "samples_per_s": batch_size * steps / total,
    }


def _decode_ms_per_step(
    cfg: PlannerConfig, data: PlannerData, batch_size: int, seed: int, repeats: int
) -> float:
    """Milliseconds per greedy decoding step of CMTP-NS (every plan runs max_steps steps)."""
    model = build_planner(replace(cfg, variant="cmtp_ns"), seed).eval()
    inputs = PlannerInputs.from_tensordict(data.collate(range(batch_size)))
    return 1e3 * _timed(lambda: model.plan(inputs), repeats) / cfg.max_steps


def _data(topo, grid, sid: str, feat_dim: int, n: int, seed: int) -> PlannerData:
    rng = np.random.default_rng(seed)
    episodes = synthetic_episodes(
        {"ag": topo}, grid, sid, n, rng, Vocab.build(WORDS), 1, DatasetConfig(), words=(30, 50)
    )
    samples, _ = episode_samples(episodes, ("ag",), max_tokens=128)
    feat = torch.from_numpy(rng.normal(size=(topo.num_nodes, feat_dim)).astype(np.float32))
    return PlannerData(samples, {(sid, "ag"): MapTensors.of(topo, feat)}, {sid: grid})


def bench_planner(scene_seed: int = 0, preset: str = "cpu", seed: int = 0) -> dict:
    """The figures listed in the module docstring, as a JSON-ready dict."""
    house, sid = generate_house(scene_seed), scene_id(scene_seed)
    store = MapStore("cache/maps", MapsConfig(), SimConfig(pano=PanoramaConfig.preset("cpu")))
    topo = store.get(house, sid, seed=0)["ag"]
    grid = NavGrid.from_house(house)
    cfg = PlannerConfig.preset(preset)
    data = _data(topo, grid, sid, cfg.node_feat_dim, 4 * BATCH, seed)
    path_nodes = [len(s.path) for s in data.samples]
    steps = 8 if preset == "cpu" else 3
    out: dict = {
        "device": "cpu",
        "torch_threads": torch.get_num_threads(),
        "scene_seed": scene_seed,
        "map_nodes": topo.num_nodes,
        "map_edges": len(topo.edges),
        "path_nodes_mean": float(np.mean(path_nodes)),
        "instruction_tokens_mean": float(np.mean([len(s.tokens) for s in data.samples])),
    }
    block = {
        "batch": BATCH,
        "cmtp_train": _train_step_times(cfg, data, BATCH, steps, seed),
        "gnn_train": _train_step_times(
            PlannerConfig.preset(preset, variant="gnn"), data, BATCH, steps, seed
        ),
        "decode_ms_per_step_batch16": _decode_ms_per_step(cfg, data, BATCH, seed, 2),
        "decode_ms_per_step_batch1": _decode_ms_per_step(cfg, data, 1, seed, 3),
    }
    out[preset] = block
    if preset == "cpu":
        paper = PlannerConfig.preset("paper")
        paper_data = _data(topo, grid, sid, paper.node_feat_dim, 2 * PAPER_BATCH, seed)
        out["paper"] = {
            "batch": PAPER_BATCH,
            "cmtp_train": _train_step_times(paper, paper_data, PAPER_BATCH, 2, seed),
        }
    return _rounded(out)


def _rounded(value):
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return round(value, 3) if isinstance(value, float) else value
