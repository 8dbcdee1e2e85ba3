"""The VLN agent as one policy: plan once per episode, gather the plan's panoramas, then control.

``build_vln_policy(planner, controller, bank)`` is a ``TensorDictSequential`` of

1. ``PlanOnce(planner)``: where ``("plan", "length")`` is 0 (the env's reset value: not planned
   yet) it runs the planner, a module writing ``("plan", "nodes")`` [B, T] (start first, -1
   padded, T <= Kmax) and ``("plan", "length")`` [B]; elsewhere the carried plan stays. The env
   carries the plan to the next step like the controller's ``("plan", "k")``, so the planner
   runs exactly once per episode, at its first step, batched over the envs that just reset.
2. ``PlanPanoramas(bank)``: ``("plan", "pano")`` [Kmax, H, W, 4], the panoramas of
   ``("plan", "nodes")`` in map ``("map", "id")`` from a ``NodePanoramaBank`` at the controller's
   panorama size and depth scale (zeros beyond the plan).
3. the controller: Algorithm 1 (C_high -> stubbornness bias -> C_low -> plan finisher, see
   :mod:`topovln.policies.controller`), or any module reading the plan and writing ``"action"``.

Example:
    >>> bank = source.panorama_bank(scenes, "ag", depth_scale=15.0, size=(32, 96))
    >>> policy = build_vln_policy(planner_module, controller_policy, bank)
    >>> td = policy(env.reset())   # plans, then acts: td["action"], td["plan", "nodes"]
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn

from topovln import keys
from topovln.maps import NodePanoramaBank


class PlanOnce(TensorDictModuleBase):
    """Runs ``planner`` on the envs whose plan is empty and keeps every other plan.

    ``planner`` reads its ``in_keys`` and writes ``PLAN_NODES`` [n, T] and ``PLAN_LENGTH`` [n]
    (or [n, 1]); the plan is padded with -1 to the carried plan's axis Kmax (T > Kmax is an
    error: make the planner's max_steps + 1 and the env's max_plan_nodes agree).
    """

    def __init__(self, planner: TensorDictModuleBase):
        super().__init__()
        self.planner = planner
        self.in_keys = list(dict.fromkeys([*planner.in_keys, keys.PLAN_NODES, keys.PLAN_LENGTH]))
        self.out_keys = [keys.PLAN_NODES, keys.PLAN_LENGTH]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        length = tensordict.get(keys.PLAN_LENGTH)
        nodes = tensordict.get(keys.PLAN_NODES)
        batch = length.shape[:-1]
        flat_len = length.reshape(-1)
        need = flat_len == 0
        if not need.any():
            return tensordict
        k_max = nodes.shape[-1]
        flat = tensordict.reshape(-1) if batch else tensordict.unsqueeze(0)
        sub = self.planner(flat[need].select(*self.planner.in_keys, strict=False))
        new_nodes, new_len = sub.get(keys.PLAN_NODES), sub.get(keys.PLAN_LENGTH).reshape(-1)
        if new_nodes.shape[-1] > k_max:
            raise ValueError(
                f"PlanOnce: the planner wrote plans of {new_nodes.shape[-1]} nodes but the env "
                f"carries at most {k_max} ({keys.PLAN_NODES}): set the planner's max_steps to "
                f"{k_max - 1} or the env's max_plan_nodes to {new_nodes.shape[-1]}"
            )
        if (new_len < 1).any():
            raise ValueError(
                f"PlanOnce: the planner wrote empty plans (lengths {new_len.tolist()})"
            )
        padded = new_nodes.new_full((new_nodes.shape[0], k_max), -1)
        padded[:, : new_nodes.shape[-1]] = new_nodes
        out_nodes = nodes.reshape(-1, k_max).clone()
        out_len = flat_len.clone()
        out_nodes[need], out_len[need] = padded, new_len.to(out_len.dtype)
        tensordict.set(keys.PLAN_NODES, out_nodes.reshape(nodes.shape))
        tensordict.set(keys.PLAN_LENGTH, out_len.reshape(length.shape))
        return tensordict


class PlanPanoramas(nn.Module):
    """``forward(map_id [..., 1], nodes [..., K]) -> plan_pano [..., K, H, W, 4]`` from
    ``bank``, zero where ``nodes`` is -1."""

    def __init__(self, bank: NodePanoramaBank):
        super().__init__()
        self.bank = bank

    def forward(self, map_id: torch.Tensor, nodes: torch.Tensor) -> torch.Tensor:
        return self.bank.gather(map_id, nodes)


def plan_panoramas(bank: NodePanoramaBank) -> TensorDictModule:
    """The ``PlanPanoramas`` stage with its keys."""
    return TensorDictModule(
        PlanPanoramas(bank), in_keys=[keys.MAP_ID, keys.PLAN_NODES], out_keys=[keys.PLAN_PANO]
    )


def build_vln_policy(
    planner: TensorDictModuleBase, controller: TensorDictModuleBase, bank: NodePanoramaBank
) -> TensorDictSequential:
    """The VLN agent: ``PlanOnce(planner)``, ``PlanPanoramas(bank)``, then ``controller``."""
    return TensorDictSequential(PlanOnce(planner), plan_panoramas(bank), controller)
