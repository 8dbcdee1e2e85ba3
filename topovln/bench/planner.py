"""``topovln bench planner``: planner training throughput on real dataset batches, and decoding.

Batches are the train split of ``--data`` (both map kinds, the dataset's own maps, paths and
instructions; node features are random of the preset's width: their values do not change the
cost). Everything is measured in this one process, on ``--device`` with torch's thread count:

- ``matmul_gflops``: the fp32 rate of a 1024 x 1024 matmul (before and after the training
  measurements, averaged), so that runs on different machines compare (``*_per_gflop`` divide
  throughputs by it);
- ``cmtp_train_episodes_per_s``: CMTP training as the preset trains it
  (``PlannerTrainConfig.preset``: plan steps sampled per path, bucketed batches, the planner
  preset's dropout), forward + backward + AdamW, batch 16;
- ``cmtp_exact_train_episodes_per_s``: every plan step of every path, unbucketed batches,
  dropout and attention dropout 0.1 (exact teacher forcing as the paper trains), and
  ``cmtp_speedup``, the ratio of the two;
- ``gnn_train_episodes_per_s``: the GNN baseline (one goal prediction per episode), on the
  preset's bucketed batches;

The three trainings alternate step by step, so their ratios hold on a shared machine.
- ``pad_fraction``: the padded share of the map tokens the attention sees in the preset's
  batches (each plan step of a sample carries its batch's largest map), and
  ``pad_fraction_unbucketed``;
- ``decode_ms_per_step_batch16`` / ``_batch1``: greedy decoding of CMTP-NS (always max_steps).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import torch

from topovln.data.files import load_vocab
from topovln.data.source import DatasetMaps
from topovln.modules.planner import PlannerConfig, PlannerInputs, build_planner, param_groups
from topovln.train.dataset import open_dataset
from topovln.train.planner import PlannerTrainConfig
from topovln.train.planner_data import MapTensors, PlannerData, episode_samples

BATCH = 16


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def matmul_gflops(device: torch.device, size: int = 1024, repeats: int = 20) -> float:
    """fp32 GFLOP/s of a ``size`` x ``size`` matmul on ``device``."""
    a = torch.randn(size, size, device=device)
    b = torch.randn(size, size, device=device)
    a @ b
    _sync(device)
    start = time.perf_counter()
    for _ in range(repeats):
        a @ b
    _sync(device)
    return 2 * size**3 * repeats / (time.perf_counter() - start) / 1e9


def real_batches_data(source: DatasetMaps, config: PlannerConfig, seed: int) -> PlannerData:
    """The train split's samples on both map kinds as training loads them (instructions cut at
    ``max_instr_len``, paths longer than ``n_traj_positions`` skipped), random node features."""
    rng = np.random.default_rng(seed)
    kinds = tuple(source.kinds)
    samples, skipped = episode_samples(
        source.episodes("train"), kinds, config.max_instr_len, config.n_traj_positions
    )
    feat_dim = config.node_feat_dim
    maps, grids = {}, {}
    for scene in sorted({s.episode.scene_id for s in samples}):
        grids[scene] = source.grid(scene)
        for kind, topo in source.maps(scene).items():
            feat = rng.normal(size=(topo.num_nodes, feat_dim)).astype(np.float32)
            maps[(scene, kind)] = MapTensors.of(topo, torch.from_numpy(feat))
    return PlannerData(samples, maps, grids, skipped)


@dataclass
class _Trainer:
    """One training setting under measurement: model, optimiser, its batches, time spent."""

    model: torch.nn.Module
    opt: torch.optim.Optimizer
    batches: list
    prefixes: int
    elapsed: float = 0.0
    episodes: int = 0


def _train_rates(
    settings: dict[str, tuple[PlannerConfig, int, int]],
    data: PlannerData,
    device: torch.device,
    batches: int,
    seed: int,
) -> dict[str, float]:
    """Training episodes/s of each setting (config, bucket pool, prefixes per path). Steps of
    the settings alternate, so a load change on a shared machine hits them all alike; the first
    step of each warms up (allocations, first kernels) and is not timed."""
    trainers = {}
    for name, (cfg, pool, prefixes) in settings.items():
        torch.manual_seed(seed)
        model = build_planner(cfg, seed).to(device).train()
        opt = torch.optim.AdamW(param_groups(model, 0.01), lr=1e-4)
        run = [b for _, b in data.batches(BATCH, np.random.default_rng(seed), pool)]
        trainers[name] = _Trainer(model, opt, run[: batches + 1], prefixes)
    for i in range(batches + 1):
        for t in trainers.values():
            batch = t.batches[i % len(t.batches)].to(device)
            _sync(device)
            start = time.perf_counter()
            out = t.model.forward_teacher_forced(batch, t.prefixes)
            t.opt.zero_grad()
            out.loss.backward()
            t.opt.step()
            _sync(device)
            if i:
                t.elapsed += time.perf_counter() - start
                t.episodes += batch.batch_size[0]
    return {name: t.episodes / t.elapsed for name, t in trainers.items()}


def _decode_ms_per_step(
    cfg: PlannerConfig, data: PlannerData, device: torch.device, batch_size: int, seed: int
) -> float:
    model = build_planner(replace(cfg, variant="cmtp_ns"), seed).to(device).eval()
    inputs = PlannerInputs.from_tensordict(data.collate(range(batch_size)).to(device))
    model.plan(inputs)
    _sync(device)
    start = time.perf_counter()
    model.plan(inputs)
    _sync(device)
    return 1e3 * (time.perf_counter() - start) / cfg.max_steps


def bench_planner(
    preset: str = "cpu",
    seed: int = 0,
    data: str = "data/topovln-cpu",
    maps_cache: str = "cache/maps",
    device: str = "cpu",
    batches: int = 8,
) -> dict:
    """The figures listed in the module docstring, as a JSON-ready dict."""
    dev = torch.device(device)
    source = open_dataset(data, maps_cache)
    train = PlannerTrainConfig.preset(preset)
    vocab = load_vocab(data)
    cfg = replace(train.planner, vocab_size=len(vocab.words))
    samples = real_batches_data(source, cfg, seed)
    order = [r for r, _ in samples.batches(BATCH, np.random.default_rng(seed), train.bucket_pool)]
    plain = [r for r, _ in samples.batches(BATCH, np.random.default_rng(seed))]
    exact = replace(cfg, dropout=0.1, attention_dropout=0.1)
    gflops = matmul_gflops(dev)
    rates = _train_rates(
        {
            "fast": (cfg, train.bucket_pool, train.prefixes_per_path),
            "exact": (exact, 0, 0),
            "gnn": (replace(cfg, variant="gnn"), train.bucket_pool, 0),
        },
        samples,
        dev,
        batches,
        seed,
    )
    fast, slow, gnn = rates["fast"], rates["exact"], rates["gnn"]
    gflops = (gflops + matmul_gflops(dev)) / 2  # before and after: the load may have changed
    out = {
        "device": str(dev),
        "preset": preset,
        "torch_threads": torch.get_num_threads(),
        "dataset": data,
        "train_samples": len(samples),
        "path_nodes_mean": float(np.mean([len(s.path) for s in samples.samples])),
        "map_nodes_mean": float(np.mean([samples.topo(r).num_nodes for r in range(len(samples))])),
        "prefixes_per_path": train.prefixes_per_path,
        "bucket_pool": train.bucket_pool,
        "dropout": cfg.dropout,
        "attention_dropout": cfg.attention_dropout,
        "matmul_gflops": gflops,
        "cmtp_train_episodes_per_s": fast,
        "cmtp_exact_train_episodes_per_s": slow,
        "cmtp_speedup": fast / slow,
        "gnn_train_episodes_per_s": gnn,
        "cmtp_train_episodes_per_s_per_gflop": fast / gflops,
        "gnn_train_episodes_per_s_per_gflop": gnn / gflops,
        "pad_fraction": samples.pad_fraction(order),
        "pad_fraction_unbucketed": samples.pad_fraction(plain),
        "decode_ms_per_step_batch16": _decode_ms_per_step(cfg, samples, dev, BATCH, seed),
        "decode_ms_per_step_batch1": _decode_ms_per_step(cfg, samples, dev, 1, seed),
    }
    return {k: round(v, 4) if isinstance(v, float) else v for k, v in out.items()}
