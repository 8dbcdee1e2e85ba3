"""C_high training samples: collected plan-following frames -> (o_prev, o_curr, o_k, phi*, rho*).

A frame's expert labels refer to subgoal ``k = ("expert", "subgoal")``, the subgoal the
controller evaluated first in that step, so the sample is the triple it saw: plan panoramas
``k - 1`` and ``k`` and the current observation. Frames whose plan is finished (``phi* = -1``)
carry no label and are dropped, and so are repeats: a frame at the same position with the same
subgoal as the frame before it in the same trajectory (after a turn or a blocked step). The
panorama has a fixed global orientation and the labels do not depend on the heading, so a repeat
is the same sample again; about half of the expert's frames are turns.

Panoramas are stored compactly: RGB as uint8 and depth as float16 already divided by the depth
scale (what the encoder reads), ``H * W * 5`` bytes each (15 kB at 32 x 96, 414 kB at the
paper's 144 x 576). ``o_curr`` is stored in the sample; the plan panoramas ``o_prev`` and
``o_k``, shared by every sample of a plan, once in a :class:`PanoramaTable` beside the buffer,
the sample keeping their rows (``o_prev_row``, ``o_k_row``); the buffer's transform looks them up
at sampling, so ``buffer.sample()`` gives whole triples. The buffer is a TorchRL
``ReplayBuffer`` over ``LazyMemmapStorage`` on disk,
filled by :func:`aggregate`: appended while there is room, then by reservoir sampling, so a
bounded buffer stays a uniform sample of everything DAgger aggregated (every iteration keeps a
share proportional to its size, the offline expert data included) instead of losing the oldest.

Example:
    >>> table = PanoramaTable(run_dir / "buffer" / "panoramas")
    >>> buffer = make_buffer(run_dir / "buffer", 40_000, batch_size=64, transform=table.resolve)
    >>> samples = frames_to_samples(collector_batch, 15.0, iteration=0, panoramas=table)
    >>> offered = aggregate(buffer, samples, 40_000, offered=0, rng=np.random.default_rng(0))
    >>> o_prev, o_curr, o_k, phi, rho = sample_inputs(buffer.sample())
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyMemmapStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement

from topovln import keys
from topovln.envs.plan_follow import EXPERT_SUBGOAL, TASK_KIND, TASK_SCENE
from topovln.train.panoramas import PanoramaTable

PANOS = ("o_prev", "o_curr", "o_k")
TRAJ_IDS = ("collector", "traj_ids")  # written by TorchRL collectors


def _compact(pano: torch.Tensor) -> TensorDict:
    """Float [N, H, W, 4] (RGB / 255, scaled depth) -> uint8 RGB + float16 depth."""
    return TensorDict(
        rgb=(pano[..., :3] * 255.0).round().clamp(0, 255).to(torch.uint8),
        depth=pano[..., 3:].to(torch.float16),
        batch_size=pano.shape[:1],
    )


def repeats(frames: TensorDictBase) -> torch.Tensor:
    """Bool [..., T]: the frame repeats the previous one of its trajectory (same position and
    subgoal). The last batch dim of ``frames`` is time, as collectors give it."""
    pos, sub = frames.get(keys.STATE_POSITION), frames.get(EXPERT_SUBGOAL)
    traj = frames.get(TRAJ_IDS)
    same = torch.zeros(frames.shape, dtype=torch.bool)
    same[..., 1:] = (
        (pos[..., 1:, :] == pos[..., :-1, :]).all(-1)
        & (sub[..., 1:] == sub[..., :-1])
        & (traj[..., 1:] == traj[..., :-1])
    )
    return same


def frames_to_samples(
    frames: TensorDictBase, depth_scale: float, iteration: int, panoramas: PanoramaTable
) -> TensorDict:
    """Labelled training samples [M] from collector frames [..., T] (time last).

    Keeps ``phi``, ``rho``, ``o_curr``, the rows of ``o_prev`` and ``o_k`` in ``panoramas``
    (new plan panoramas are added to it) and, for diagnostics, the task kind, the house seed, the
    subgoal index and the DAgger ``iteration`` that collected the frame.
    """
    flat = frames[(frames.get(keys.EXPERT_PHI) >= 0) & ~repeats(frames)]
    n = flat.shape[0]
    k = flat.get(EXPERT_SUBGOAL).long()
    plan = flat.get(keys.PLAN_PANO)
    rows = torch.arange(n)
    curr = torch.cat(
        [flat.get(keys.OBS_RGB).float() / 255.0, flat.get(keys.OBS_DEPTH).float() / depth_scale],
        dim=-1,
    )
    plan_rows = panoramas.add(_compact(torch.cat([plan[rows, k - 1], plan[rows, k]])))
    return TensorDict(
        o_prev_row=plan_rows[:n],
        o_curr=_compact(curr),
        o_k_row=plan_rows[n:],
        phi=flat.get(keys.EXPERT_PHI).long(),
        rho=flat.get(keys.EXPERT_RHO).float(),
        kind=flat.get(TASK_KIND).reshape(n).long(),
        scene=flat.get(TASK_SCENE).reshape(n).long(),
        subgoal=k,
        iteration=torch.full((n,), iteration, dtype=torch.int64),
        batch_size=[n],
    )


def sample_inputs(
    batch: TensorDictBase,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(o_prev, o_curr, o_k) float [B, H, W, 4] as the encoder reads them, phi [B], rho [B],
    from whole samples (``buffer.sample()``, or ``PanoramaTable.resolve(samples)``)."""
    panos = tuple(
        torch.cat([batch[name, "rgb"].float() / 255.0, batch[name, "depth"].float()], dim=-1)
        for name in PANOS
    )
    return (*panos, batch["phi"], batch["rho"])


def make_buffer(
    path: str | Path,
    max_size: int,
    batch_size: int,
    transform: Callable[[TensorDictBase], TensorDictBase] | None = None,
) -> ReplayBuffer:
    """Replay buffer of samples on disk under ``path`` (its storage in ``path/storage``).

    ``buffer.dumps(path)`` then only writes its metadata (the storage already lives there) and
    ``buffer.loads(path)`` maps it back. Sampling draws without replacement, so
    ``len(buffer) // batch_size`` draws are one epoch; ``transform`` is applied to every sampled
    batch (C_high's: :meth:`PanoramaTable.resolve`).
    """
    if max_size < 1 or batch_size < 1:
        raise ValueError(
            f"make_buffer: max_size={max_size} and batch_size={batch_size} must be >= 1"
        )
    path = Path(path)
    storage = LazyMemmapStorage(max_size, scratch_dir=path / "storage", existsok=True)
    return ReplayBuffer(
        storage=storage,
        sampler=SamplerWithoutReplacement(drop_last=True),
        batch_size=batch_size,
        transform=transform,
    )


def aggregate(
    buffer: ReplayBuffer,
    samples: TensorDictBase,
    capacity: int,
    offered: int,
    rng: np.random.Generator,
) -> int:
    """Add ``samples`` to ``buffer`` (at most ``capacity`` samples) after ``offered`` earlier
    ones; returns the new number offered.

    While there is room they are appended. Once the buffer is full, the t-th sample ever
    offered replaces a uniformly drawn slot with probability capacity / t and is dropped
    otherwise (reservoir sampling, Vitter's algorithm R): the buffer is a uniform sample of all
    offered samples. The draws come from ``rng``, so an iteration redone with the same seed and
    samples writes the same slots.
    """
    room = max(capacity - len(buffer), 0)
    head, tail = samples[:room], samples[room:]
    if len(head):
        buffer.extend(head)
    if len(tail):
        t = offered + room + np.arange(1, len(tail) + 1)
        slot = np.floor(rng.random(len(tail)) * t).astype(np.int64)
        kept = np.flatnonzero(slot < capacity)
        # Of two samples drawn to one slot the later wins, as in the sequential algorithm.
        slots, last = np.unique(slot[kept][::-1], return_index=True)
        rows = kept[::-1][last]
        if len(rows):
            buffer.storage.set(torch.from_numpy(slots), tail[torch.from_numpy(rows)])
    return offered + len(samples)
