"""Training losses: per-step action losses for the cmtp variants, goal CE for the GNN baseline."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from topovln.modules.planner.actions import action_log_probs


def step_loss(
    variant: str,
    node_logits: torch.Tensor,
    stop_logit: torch.Tensor | None,
    last: torch.Tensor,
    target: torch.Tensor,
    stop_bce_weight: float = 0.5,
) -> torch.Tensor:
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
        ce = -node_lp.gather(1, target[node_rows, None]).sum() / max(int(node_rows.sum()), 1)
        bce = F.binary_cross_entropy_with_logits(stop_logit, is_stop.float(), reduction="sum")
        return (1 - stop_bce_weight) * ce + stop_bce_weight * bce / max(k, 1)
    lp = action_log_probs(variant, node_logits, stop_logit, last)
    return -lp.gather(1, target[:, None]).sum() / max(k, 1)


def goal_loss(goal_logits: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """GNN baseline: cross entropy over nodes [B, N] (-inf at padding) of the goal node [B]."""
    return F.cross_entropy(goal_logits, goal)
