"""torch.distributed for training under torchrun: one process per rank, found through torchrun's
environment (RANK, WORLD_SIZE, LOCAL_RANK); without it everything here is a no-op for one
process, so training code calls these helpers unconditionally.

The process group is gloo for CPU tensors and, on a CUDA machine, NCCL for CUDA tensors (one
group serves both: backend "cpu:gloo,cuda:nccl"); each rank trains on the GPU of its LOCAL_RANK.
Rank 0 is the one writer (run directory, checkpoints, logs, wandb).

BatchNorm under data parallelism normalises over each rank's share of the batch unless its
statistics are synchronised; torch's ``SyncBatchNorm`` is CUDA-only, so on the CPU
``sync_batchnorm`` swaps in ``CPUSyncBatchNorm``, which reduces the batch statistics over the ranks
with torch's differentiable all-reduce. Either way a model trained on a sharded global batch sees
the statistics of that global batch, as one process would.

Example (under ``torchrun --nproc_per_node 2``):
    >>> with process_group():  # doctest: +SKIP
    ...     model = data_parallel(sync_batchnorm(model), device)
    ...     mine = shard(len(rows))  # this rank's positions in a global batch
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import timedelta
from typing import Any, TypeVar

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torch.distributed import _functional_collectives as funcol

__all__ = [
    "CPUSyncBatchNorm",
    "all_sum",
    "barrier",
    "broadcast",
    "data_parallel",
    "gather",
    "is_main",
    "local_rank",
    "main_first",
    "own",
    "process_group",
    "rank",
    "rank_seed",
    "shard",
    "sync_batchnorm",
    "world_size",
]

T = TypeVar("T")


def _env_int(name: str, default: int) -> int:
    value = os.environ.get(name)
    if value is None:
        return default
    try:
        return int(value)
    except ValueError:
        raise ValueError(f"environment variable {name}={value!r}: expected an integer") from None


def world_size() -> int:
    """Processes in the job: torchrun's WORLD_SIZE, 1 without torchrun."""
    return _env_int("WORLD_SIZE", 1)


def rank() -> int:
    """This process's rank in [0, world_size()): torchrun's RANK, 0 without torchrun."""
    return _env_int("RANK", 0)


def local_rank() -> int:
    """This process's rank on its machine (its GPU index): torchrun's LOCAL_RANK, 0 without."""
    return _env_int("LOCAL_RANK", 0)


def is_main() -> bool:
    """Whether this process is rank 0, the one that writes files and logs."""
    return rank() == 0


def active() -> bool:
    """Whether a process group of more than one process is up."""
    return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


def timeout_minutes() -> int:
    """How long a rank waits in a collective: TOPOVLN_DIST_TIMEOUT_MIN, 180 by default (the
    ranks > 0 of a DAgger run wait while rank 0 collects and evaluates)."""
    return _env_int("TOPOVLN_DIST_TIMEOUT_MIN", 180)


@contextmanager
def process_group() -> Iterator[None]:
    """Join the job's process group for the duration of the block when torchrun started more
    than one process (gloo; NCCL as well for CUDA tensors when a GPU is present, after selecting
    the GPU of LOCAL_RANK); otherwise do nothing. The group is destroyed on exit."""
    if world_size() < 2 or dist.is_initialized():
        yield
        return
    backend = "gloo"
    if torch.cuda.is_available():
        torch.cuda.set_device(local_rank() % torch.cuda.device_count())
        backend = "cpu:gloo,cuda:nccl"
    dist.init_process_group(backend, timeout=timedelta(minutes=timeout_minutes()))
    try:
        yield
    finally:
        dist.destroy_process_group()


def barrier() -> None:
    """Wait until every rank gets here (nothing for one process)."""
    if active():
        dist.barrier()


@contextmanager
def main_first() -> Iterator[None]:
    """Run the block on rank 0 first, then on the other ranks together: for work that fills
    caches or writes shared files (node features, a pretrained encoder) that the others then
    read instead of racing to write."""
    if not is_main():
        barrier()
    yield
    if is_main():
        barrier()


def broadcast(value: T) -> T:
    """Rank 0's `value` (any picklable object) on every rank."""
    if not active():
        return value
    box = [value]
    dist.broadcast_object_list(box, src=0)
    return box[0]


def gather(value: T) -> list[T]:
    """Every rank's `value`, in rank order, on every rank ([value] for one process)."""
    if not active():
        return [value]
    out: list[Any] = [None] * dist.get_world_size()
    dist.all_gather_object(out, value)
    return out


def own(per_rank: list[T] | None, single: T) -> T | None:
    """This rank's entry of a per-rank list that `gather` collected for a checkpoint, when as
    many ranks saved it as run now; otherwise `single` (what one process saves) on rank 0 and
    None on the others, which keep their own fresh state."""
    if per_rank is not None and len(per_rank) == world_size():
        return per_rank[rank()]
    return single if is_main() else None


def rank_seed(seed: int) -> int:
    """A seed of this rank's own random streams (dropout, augmentation) from the run's `seed`:
    `seed` itself on rank 0, distinct values on the others."""
    if is_main():
        return seed
    return int(np.random.SeedSequence([seed, rank()]).generate_state(1)[0])


def all_sum(tensor: torch.Tensor, group: Any = None) -> torch.Tensor:
    """The sum of `tensor` over the ranks (of `group`; default all), a new tensor (`tensor`
    itself for one process). Not differentiable: for counts and logged values."""
    if not active():
        return tensor
    out = tensor.detach().clone()
    dist.all_reduce(out, group=group)
    return out


def shard(n: int) -> np.ndarray:
    """This rank's positions in a global batch of `n` rows: every world_size()-th from its
    rank, so ranks split a batch sorted by size evenly and together cover it once."""
    return np.arange(n)[rank() :: world_size()]


def data_parallel(model: nn.Module, device: torch.device) -> nn.Module:
    """`model` wrapped in DistributedDataParallel when a process group is up (on its GPU for
    CUDA); `model` itself otherwise. DDP averages the gradients over the ranks in backward."""
    if not active():
        return model
    if device.type == "cuda":
        index = device.index if device.index is not None else torch.cuda.current_device()
        return nn.parallel.DistributedDataParallel(model, device_ids=[index])
    return nn.parallel.DistributedDataParallel(model)


def sync_batchnorm(model: nn.Module, device: torch.device) -> nn.Module:
    """`model` with its BatchNorm layers computing statistics over the whole global batch when
    a process group is up: torch's SyncBatchNorm on CUDA, CPUSyncBatchNorm on the CPU. State
    dict keys are unchanged, so checkpoints load into the plain model."""
    if not active():
        return model
    if device.type == "cuda":
        return nn.SyncBatchNorm.convert_sync_batchnorm(model)
    group = dist.new_group(backend="gloo")  # apart from DDP's gradient all-reduces
    return _swap_batchnorm(model, group)


def _swap_batchnorm(module: nn.Module, group: Any) -> nn.Module:
    plain = (nn.BatchNorm1d, nn.BatchNorm2d, nn.BatchNorm3d)
    if isinstance(module, plain) and not isinstance(module, CPUSyncBatchNorm):
        new = CPUSyncBatchNorm(
            module.num_features,
            module.eps,
            module.momentum,
            module.affine,
            module.track_running_stats,
            group=group,
        )
        # The same parameter and buffer objects, as torch's convert_sync_batchnorm keeps them.
        new.weight, new.bias = module.weight, module.bias
        new.running_mean, new.running_var = module.running_mean, module.running_var
        new.num_batches_tracked = module.num_batches_tracked
        new.train(module.training)
        return new
    for name, child in module.named_children():
        setattr(module, name, _swap_batchnorm(child, group))
    return module


def _summed(tensor: torch.Tensor, group: Any) -> torch.Tensor:
    """Differentiable sum over the ranks (the backward sums the gradients over the ranks)."""
    return funcol.wait_tensor(funcol.all_reduce(tensor, "sum", group))


class CPUSyncBatchNorm(nn.modules.batchnorm._BatchNorm):
    """BatchNorm (1d, 2d or 3d: input [N, C, *]) whose training statistics are those of every
    rank's batch together (torch's SyncBatchNorm, for CPU tensors). Mean and variance are
    reduced in two passes with torch's differentiable all-reduce (functional collectives), so
    gradients flow through the statistics as in one process on the concatenated batch;
    evaluation uses the running statistics."""

    def __init__(self, *args: Any, group: Any = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.group = group

    def _check_input_dim(self, x: torch.Tensor) -> None:
        if x.dim() < 2:
            raise ValueError(f"CPUSyncBatchNorm: expected [N, C, *], got {list(x.shape)}")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training:
            return super().forward(x)
        self._check_input_dim(x)
        group = dist.group.WORLD if self.group is None else self.group
        dims = [0, *range(2, x.dim())]  # all but the channels
        shape = [1, -1] + [1] * (x.dim() - 2)
        count = all_sum(x.new_tensor(float(x.numel() // x.shape[1])), group)
        if count < 2:
            raise ValueError(f"CPUSyncBatchNorm: {int(count)} value(s) per channel over all ranks")
        mean = _summed(x.sum(dims), group) / count
        centred = x - mean.view(shape)
        var = _summed((centred * centred).sum(dims), group) / count
        if self.track_running_stats:
            self._track(mean.detach(), var.detach() * (count / (count - 1)))
        out = centred * torch.rsqrt(var + self.eps).view(shape)
        return out * self.weight.view(shape) + self.bias.view(shape) if self.affine else out

    @torch.no_grad()
    def _track(self, mean: torch.Tensor, unbiased_var: torch.Tensor) -> None:
        self.num_batches_tracked += 1
        m = self.momentum if self.momentum is not None else 1 / float(self.num_batches_tracked)
        self.running_mean.mul_(1 - m).add_(mean, alpha=m)
        self.running_var.mul_(1 - m).add_(unbiased_var, alpha=m)
