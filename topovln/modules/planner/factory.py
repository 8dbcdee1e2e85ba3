"""Build a planner from its config, and AdamW parameter groups for it."""

from __future__ import annotations

import torch
from torch import nn

from topovln.modules.planner.baseline_gnn import GNNPlanner
from topovln.modules.planner.cmtp import CMTP
from topovln.modules.planner.config import PlannerConfig


def build_planner(config: PlannerConfig, seed: int = 0) -> CMTP | GNNPlanner:
    """The planner `config.variant` names, initialised from `seed` (global RNG left untouched).

    Example:
        >>> model = build_planner(PlannerConfig.preset("cpu", variant="cmtp_r"), seed=1)
        >>> type(model).__name__
        'CMTP'
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return GNNPlanner(config) if config.variant == "gnn" else CMTP(config)


_NORMS = (nn.LayerNorm, nn.modules.batchnorm._BatchNorm)


def param_groups(model: nn.Module, weight_decay: float) -> list[dict]:
    """Two AdamW groups: decay on all weights but biases and normalisation (LayerNorm, BatchNorm)
    weights, as in the paper ("weight decay of 0.01 on all non-bias and layer normalization
    weights" read as: no decay on those). Embeddings and learned tokens are decayed, as in BERT.

    Example:
        >>> opt = torch.optim.AdamW(param_groups(model, 0.01), lr=2e-5)  # doctest: +SKIP
    """
    if weight_decay < 0:
        raise ValueError(f"param_groups: weight_decay={weight_decay!r} must be >= 0")
    no_decay = {
        id(p)
        for module in model.modules()
        for name, p in module.named_parameters(recurse=False)
        if name == "bias" or isinstance(module, _NORMS)
    }
    params = [p for p in model.parameters() if p.requires_grad]
    return [
        {"params": [p for p in params if id(p) not in no_decay], "weight_decay": weight_decay},
        {"params": [p for p in params if id(p) in no_decay], "weight_decay": 0.0},
    ]
