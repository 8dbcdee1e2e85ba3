"""``topovln bench controller``'s training part: C_high's rate at 1 and 2 threads and the
storage figures, on samples made from synthetic frames at the cpu preset's panorama size."""

from __future__ import annotations

import torch
from tensordict import TensorDict

from topovln import keys
from topovln.bench.controller import _train_rate
from topovln.envs.plan_follow import EXPERT_SUBGOAL, TASK_KIND, TASK_SCENE
from topovln.train.controller import DaggerConfig
from topovln.train.panoramas import PanoramaTable
from topovln.train.samples import TRAJ_IDS, frames_to_samples

N, KMAX = 40, 4


def synthetic_samples(cfg: DaggerConfig, table: PanoramaTable) -> TensorDict:
    """N frames of one 4-node plan (so its panoramas are stored once) at cfg's panorama size."""
    h, w = cfg.controller.pano_height, cfg.controller.pano_width
    g = torch.Generator().manual_seed(0)
    plan = torch.rand(KMAX, h, w, 4, generator=g)
    frames = TensorDict(
        {
            keys.PLAN_PANO: plan.expand(N, *plan.shape).clone(),
            keys.OBS_RGB: torch.randint(0, 256, (N, h, w, 3), generator=g).to(torch.uint8),
            keys.OBS_DEPTH: torch.rand(N, h, w, 1, generator=g) * 5,
            keys.EXPERT_PHI: torch.randint(0, 24, (N,), generator=g),
            keys.EXPERT_RHO: torch.rand(N, generator=g),
            EXPERT_SUBGOAL: torch.arange(N) % (KMAX - 1) + 1,
            TASK_KIND: torch.ones(N, 1, dtype=torch.int64),
            TASK_SCENE: torch.zeros(N, 1, dtype=torch.int64),
            keys.STATE_POSITION: torch.arange(2 * N, dtype=torch.float32).reshape(N, 2),
            TRAJ_IDS: torch.zeros(N, dtype=torch.int64),
        },
        batch_size=[N],
    )
    return frames_to_samples(frames, cfg.env.depth_scale, 0, table)


def test_training_rate_at_one_and_two_threads_and_the_bytes_a_sample_takes(tmp_path):
    cfg = DaggerConfig.preset("cpu")
    table = PanoramaTable(tmp_path / "panoramas")
    samples = synthetic_samples(cfg, table)
    threads = torch.get_num_threads()
    report = _train_rate(cfg, samples, 2, table, tmp_path / "buffer")
    assert torch.get_num_threads() == threads  # the caller's thread count comes back
    one, two = report["train_samples_per_s_1t"], report["train_samples_per_s_2t"]
    assert one > 0 and two > 0
    assert report["train_speedup_2t"] == round(two / one, 3)
    assert report["samples_collected"] == N and report["panorama_rows"] == KMAX
    inline = report["sample_bytes"] + 2 * table.row_bytes
    assert report["inline_bytes_per_sample"] == inline
    shared = report["sample_bytes"] + KMAX * table.row_bytes / N
    assert report["stored_bytes_per_sample"] == round(shared, 1) < inline
