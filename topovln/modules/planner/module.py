"""TensorDictModule wrapper: map + instruction + start node in, plan nodes and length out."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from topovln import keys
from topovln.modules.planner.baseline_gnn import GNNPlanner
from topovln.modules.planner.batch import (
    INSTR_INPUT_KEYS,
    MAP_INPUT_KEYS,
    PLAN_START,
    PlannerInputs,
)
from topovln.modules.planner.cmtp import CMTP
from topovln.modules.planner.config import PlannerConfig


class _PlanFromTensors(nn.Module):
    """Adapter from TensorDictModule's positional tensors to `model.plan`."""

    def __init__(self, model: CMTP | GNNPlanner, config: PlannerConfig) -> None:
        super().__init__()
        self.model = model
        self.max_steps = config.max_steps
        self.beam_width = config.beam_width

    def forward(self, *tensors: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        inputs = PlannerInputs(*tensors)
        inputs.validate()
        return self.model.plan(inputs, self.max_steps, self.beam_width)


class PlannerModule(TensorDictModule):
    """Plans for a batch: reads MAP_*, INSTR_* and ("plan", "start") int64 [B]; writes
    PLAN_NODES int64 [B, max_steps + 1] (start first, -1 padded) and PLAN_LENGTH int64 [B].

    `config` supplies the decoding options (max_steps, beam_width) and must name the model's
    variant. Put the model in eval mode before planning (BatchNorm, dropout); a checkpoint loads
    reading a dataset's token ids with ``load_planner(path, vocab=...)``.

    Example:
        >>> cfg = PlannerConfig.preset("cpu")
        >>> planner = PlannerModule(build_planner(cfg).eval(), cfg)  # doctest: +SKIP
        >>> td = planner(td)  # td[keys.PLAN_NODES], td[keys.PLAN_LENGTH]  # doctest: +SKIP
    """

    def __init__(self, model: CMTP | GNNPlanner, config: PlannerConfig) -> None:
        if model.config.variant != config.variant:
            raise ValueError(
                f"PlannerModule: config.variant={config.variant!r} but the model is "
                f"{model.config.variant!r}"
            )
        super().__init__(
            _PlanFromTensors(model, config),
            in_keys=[*MAP_INPUT_KEYS, *INSTR_INPUT_KEYS, PLAN_START],
            out_keys=[keys.PLAN_NODES, keys.PLAN_LENGTH],
        )
