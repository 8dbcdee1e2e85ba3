"""Each cmtp variant's action space: a node id 0..N-1, or N for "stop the plan here".

CMTP-R has no [STOP] token: its stop action is predicting the last node again, so that node's
probability moves to column N. CMTP-NS never stops (column N is -inf). CMTP-BCE factorises
p(node) = (1 - sigmoid(s)) softmax(nodes), p(stop) = sigmoid(s).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def action_log_probs(
    variant: str, node_logits: torch.Tensor, stop_logit: torch.Tensor | None, last: torch.Tensor
) -> torch.Tensor:
    """Log-probabilities [K, N + 1] of the next action; column N is stop.

    node_logits [K, N] hold -inf at nodes that may not come next; stop_logit [K] is the [STOP]
    token's logit (None without one); last [K] is the plan's last node.
    """
    n_rows = node_logits.shape[0]
    if variant == "cmtp":
        return F.log_softmax(torch.cat([node_logits, stop_logit[:, None]], 1), 1)
    node_lp = F.log_softmax(node_logits, 1)
    if variant == "cmtp_bce":
        return torch.cat(
            [F.logsigmoid(-stop_logit)[:, None] + node_lp, F.logsigmoid(stop_logit)[:, None]], 1
        )
    rows = torch.arange(n_rows, device=node_logits.device)
    if variant == "cmtp_r":
        stop = node_lp[rows, last]
        return torch.cat(
            [node_lp.index_put((rows, last), stop.new_tensor(-torch.inf)), stop[:, None]], 1
        )
    if variant == "cmtp_ns":
        return torch.cat([node_lp, node_lp.new_full((n_rows, 1), -torch.inf)], 1)
    raise ValueError(f"action_log_probs: variant {variant!r} has no autoregressive action space")


def choose_actions(
    variant: str, node_logits: torch.Tensor, stop_logit: torch.Tensor | None, last: torch.Tensor
) -> torch.Tensor:
    """Greedy next action [K] in 0..N (N = stop); CMTP-BCE stops when sigmoid(stop_logit) > 0.5."""
    if variant == "cmtp_bce":
        n = node_logits.shape[1]
        return torch.where(stop_logit > 0, n, node_logits.argmax(1))
    return action_log_probs(variant, node_logits, stop_logit, last).argmax(1)
