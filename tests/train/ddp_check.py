"""Run under torchrun by test_planner_ddp.py: data-parallel pieces against one process, in float64.

Every rank computes the one-process reference itself (the whole batch, plain BatchNorm1d), then
its share under DistributedDataParallel; rank 0 writes the largest differences as JSON to argv[1].
"""

from __future__ import annotations

import copy
import json
import sys

import numpy as np
import torch
from torch import nn

from topovln import distributed
from topovln.modules.planner.loss import Means, mean_of
from topovln.train.planner import global_means

CPU = torch.device("cpu")


def gap(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).detach().abs().max())


def batchnorm_gap(model: nn.Module, x: torch.Tensor, target: torch.Tensor) -> float:
    """`model` (its BatchNorm at index 1) on a sharded batch vs the whole batch: outputs, input
    gradients (a rank's loss is the world size times its share), averaged parameter gradients
    and running statistics after two passes."""
    model = model.double()
    ref = copy.deepcopy(model)
    net = distributed.data_parallel(distributed.sync_batchnorm(model, CPU), CPU)
    assert isinstance(model[1], distributed.CPUSyncBatchNorm)
    mine = torch.from_numpy(distributed.shard(len(x)))
    worst = 0.0
    for _ in range(2):
        xs, xr = x[mine].clone().requires_grad_(), x.clone().requires_grad_()
        ys, yr = net(xs), ref(xr)
        rank_loss, _, _ = global_means(mean_of(((ys - target[mine]) ** 2).squeeze(1)), mean_of(ys))
        rank_loss.backward()
        ((yr - target) ** 2).mean().backward()
        worst = max(
            worst, gap(ys, yr[mine]), gap(xs.grad, xr.grad[mine] * distributed.world_size())
        )
        for p, q in zip(model.parameters(), ref.parameters(), strict=True):
            worst = max(worst, gap(p.grad, q.grad))
            p.grad = q.grad = None
    for name in ("running_mean", "running_var"):
        worst = max(worst, gap(getattr(model[1], name), getattr(ref[1], name)))
    return worst


def means_gap(x: torch.Tensor) -> float:
    """A two-term loss (like cmtp_bce: means over different item counts) on uneven shards:
    the gradient DDP averages and the logged global loss vs one process's."""
    torch.manual_seed(1)
    model = nn.Linear(4, 1).double()
    ref = copy.deepcopy(model)
    net = distributed.data_parallel(model, CPU)
    cut = 3  # rank 0 holds 3 rows, rank 1 the rest
    mine = slice(0, cut) if distributed.rank() == 0 else slice(cut, None)

    def loss_of(m: nn.Module, rows: torch.Tensor) -> Means:
        y = m(rows).squeeze(1)
        first = y[y > 0]  # a term over some of the items only
        totals = torch.stack([(first**2).sum(), y.abs().sum()])
        counts = torch.tensor([float(first.numel()), float(y.numel())], dtype=torch.float64)
        return Means((0.3, 0.7), totals, counts)

    rank_loss, logged, _ = global_means(loss_of(net, x[mine]), mean_of(x[mine, 0]))
    rank_loss.backward()
    reference = loss_of(ref, x).value()
    reference.backward()
    worst = abs(logged - float(reference.detach()))
    for p, q in zip(model.parameters(), ref.parameters(), strict=True):
        worst = max(worst, gap(p.grad, q.grad))
    return worst


def main(out: str) -> None:
    torch.manual_seed(0)
    x = torch.from_numpy(np.random.default_rng(0).normal(size=(10, 4)))
    target = torch.from_numpy(np.random.default_rng(1).normal(size=(10, 1)))
    with distributed.process_group():
        assert distributed.world_size() == 2, "run me with torchrun --nproc_per_node 2"
        rows = sorted(int(r) for part in distributed.gather(distributed.shard(7)) for r in part)
        result = {
            "shards_cover_once": rows == list(range(7)),
            "broadcast": distributed.broadcast(distributed.rank()),
            "batchnorm_max_gap": max(
                batchnorm_gap(
                    nn.Sequential(nn.Linear(4, 6), nn.BatchNorm1d(6), nn.Linear(6, 1)), x, target
                ),
                batchnorm_gap(
                    nn.Sequential(
                        nn.Conv2d(2, 3, 3, padding=1),
                        nn.BatchNorm2d(3),
                        nn.Flatten(),
                        nn.Linear(12, 1),
                    ),
                    x.reshape(10, 2, 2, 1).repeat(1, 1, 1, 2),
                    target,
                ),
            ),
            "means_max_gap": means_gap(x),
        }
        if distributed.is_main():
            with open(out, "w") as f:
                json.dump(result, f)


if __name__ == "__main__":
    main(sys.argv[1])
