"""Training losses: per-step action losses for the cmtp variants, goal CE for the GNN baseline.

Every loss (and accuracy) is a weighted sum of means over items (plan steps, goals), kept as
`Means`: totals and counts. One process reads `Means.value()`; ranks that each hold a shard of a
global batch divide by the counts summed over the ranks instead, so the loss of each rank, scaled
by the number of ranks, has gradients that average to those of the global batch's loss (see
`topovln.train.planner`).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from topovln.modules.planner.actions import action_log_probs


@dataclass(frozen=True)
class Means:
    """sum_j weights[j] * totals[j] / counts[j]: a loss made of means over items.

    Example:
        >>> m = Means((1.0,), torch.tensor([6.0]), torch.tensor([3.0]))
        >>> float(m.value()), float(m.value(torch.tensor([6.0])))  # own counts, all ranks'
        (2.0, 1.0)
    """

    weights: tuple[float, ...]
    totals: torch.Tensor  # float [J]: the sum of the items' values of each term
    counts: torch.Tensor  # float [J]: the number of items of each term

    def value(self, counts: torch.Tensor | None = None) -> torch.Tensor:
        """The weighted means, dividing by `counts` (default: this batch's own)."""
        counts = self.counts if counts is None else counts.to(self.totals.device)
        weights = torch.tensor(self.weights, dtype=self.totals.dtype, device=self.totals.device)
        return (weights * self.totals / counts.clamp(min=1)).sum()

    def plus(self, other: Means, weight: float = 1.0) -> Means:
        """self + weight * other, its terms kept apart (so ranks still reduce each's counts).

        Example:
            >>> a = mean_of(torch.tensor([1.0, 3.0]))
            >>> float(a.plus(mean_of(torch.tensor([4.0])), 0.5).value())
            4.0
        """
        return Means(
            self.weights + tuple(weight * w for w in other.weights),
            torch.cat([self.totals, other.totals]),
            torch.cat([self.counts, other.counts]),
        )


def mean_of(values: torch.Tensor) -> Means:
    """The plain mean of `values` [K] as Means."""
    return Means((1.0,), values.sum()[None], values.new_tensor([values.numel()], dtype=torch.float))


def step_loss(
    variant: str,
    node_logits: torch.Tensor,
    stop_logit: torch.Tensor | None,
    last: torch.Tensor,
    target: torch.Tensor,
    stop_bce_weight: float = 0.5,
) -> Means:
    """Mean loss over K teacher-forced steps; target [K] is an action id (N = stop).

    cmtp, cmtp_r, cmtp_ns: cross entropy over the variant's action space (for cmtp_r that is CE
    over nodes with the last node as the stop target). cmtp_bce: (1 - w) CE over nodes on the
    steps whose target is a node + w BCE of the stop logit on every step.
    """
    k, n = node_logits.shape
    if variant == "cmtp_bce":
        is_stop = target == n
        node_rows = ~is_stop
        node_lp = F.log_softmax(node_logits[node_rows], 1)
        ce = -node_lp.gather(1, target[node_rows, None]).sum()
        bce = F.binary_cross_entropy_with_logits(stop_logit, is_stop.float(), reduction="sum")
        counts = torch.stack([node_rows.sum(), node_rows.new_tensor(k, dtype=torch.long)])
        w = stop_bce_weight
        return Means((1 - w, w), torch.stack([ce, bce]), counts.float())
    lp = action_log_probs(variant, node_logits, stop_logit, last)
    return mean_of(-lp.gather(1, target[:, None]).squeeze(1))


def goal_loss(
    goal_logits: torch.Tensor, goal: torch.Tensor, near: torch.Tensor | None = None
) -> Means:
    """The GNN baseline's loss, and the cmtp variants' goal loss (`PlannerConfig.goal_loss_weight`)
    over goal_logits [B, N] (-inf at padding): cross entropy of the goal node [B]; with `near`
    (bool [B, N], goal_target="radius"), -log of the probability on its nodes together.

    Example:
        >>> logits, near = torch.zeros(1, 4), torch.tensor([[True, True, False, False]])
        >>> round(float(goal_loss(logits, torch.tensor([0]), near).value()), 4)  # -log(2 / 4)
        0.6931
    """
    if near is None:
        return mean_of(F.cross_entropy(goal_logits, goal, reduction="none"))
    total = torch.logsumexp(goal_logits, 1)
    return mean_of(total - torch.logsumexp(goal_logits.masked_fill(~near, -torch.inf), 1))


def goal_hits(goal_logits: torch.Tensor, goal: torch.Tensor, near: torch.Tensor | None) -> Means:
    """Share of rows whose top-scoring node is the goal node, or (with `near`) one of its nodes."""
    top = goal_logits.argmax(1)
    hit = top == goal if near is None else near.gather(1, top[:, None]).squeeze(1)
    return mean_of(hit.float())
