"""The VLN policy's own stages: the planner runs once per episode, the plan's panoramas are
gathered from the map."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from topovln import keys
from topovln.maps import NodePanoramaBank, TopoMap
from topovln.policies.vln import PlanOnce, PlanPanoramas, plan_panoramas


class CountingPlanner(nn.Module):
    """Plans [start, start + 1] and counts the envs it planned for."""

    def __init__(self, length: int = 2):
        super().__init__()
        self.calls: list[int] = []
        self.length = length

    def forward(self, start: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        self.calls.append(len(start))
        nodes = start[:, None] + torch.arange(self.length)
        return nodes, torch.full_like(start, self.length)


def state(lengths: list[int], k_max: int = 4) -> TensorDict:
    b = len(lengths)
    return TensorDict(
        {
            keys.PLAN_START: torch.arange(b),
            keys.PLAN_NODES: torch.full((b, k_max), -1),
            keys.PLAN_LENGTH: torch.tensor(lengths).reshape(b, 1),
        },
        batch_size=[b],
    )


def plan_once(planner: CountingPlanner) -> PlanOnce:
    return PlanOnce(
        TensorDictModule(planner, [keys.PLAN_START], [keys.PLAN_NODES, keys.PLAN_LENGTH])
    )


def test_plans_only_where_the_plan_is_empty_and_keeps_the_rest():
    planner = CountingPlanner()
    td = state([0, 3, 0])
    td[keys.PLAN_NODES][1] = torch.tensor([7, 8, 9, -1])
    out = plan_once(planner)(td)
    assert planner.calls == [2]  # envs 0 and 2 only, batched
    assert out[keys.PLAN_NODES].tolist() == [[0, 1, -1, -1], [7, 8, 9, -1], [2, 3, -1, -1]]
    assert out[keys.PLAN_LENGTH].flatten().tolist() == [2, 3, 2]
    plan_once(planner)(out)
    assert planner.calls == [2]  # planned already: the planner does not run again


def test_a_plan_longer_than_the_carried_axis_is_an_error():
    with pytest.raises(ValueError, match="max_steps to 3"):
        plan_once(CountingPlanner(length=5))(state([0]))


def fake_map(n: int, value: float) -> TopoMap:
    """A map of ``n`` nodes whose node ``i`` panorama has RGB (value + i) and depth 1 m."""
    shade = (value + np.arange(n, dtype=np.uint8))[:, None, None, None]
    rgb = np.ones((n, 2, 4, 3), np.uint8) * shade
    g = nx.path_graph(n)
    for i in g:
        g.nodes[i]["pos"] = (float(i), 0.0)
    return TopoMap.from_graph(
        "ag", f"s{value}", g, np.full(n, -1), rgb, np.ones((n, 2, 4, 1), np.float32)
    )


def test_plan_panoramas_gathers_nodes_by_map_id_and_zeroes_padding():
    maps = {7: fake_map(3, 10), 2: fake_map(2, 50)}
    bank = NodePanoramaBank(maps, depth_scale=2.0)
    nodes = torch.tensor([[2, 0, -1], [1, -1, -1]])
    map_id = torch.tensor([[7], [2]])
    out = PlanPanoramas(bank)(map_id, nodes)
    assert out.shape == (2, 3, 2, 4, 4)
    want = {m: torch.from_numpy(t.node_pano(2.0)) for m, t in maps.items()}
    assert torch.equal(out[0, 0], want[7][2]) and torch.equal(out[0, 1], want[7][0])
    assert torch.equal(out[1, 0], want[2][1]) and out[0, 2].eq(0).all() and out[1, 1:].eq(0).all()
    assert torch.allclose(out[0, 0, 0, 0], torch.tensor([12 / 255, 12 / 255, 12 / 255, 0.5]))
    td = TensorDict({keys.MAP_ID: map_id, keys.PLAN_NODES: nodes}, batch_size=[2])
    assert torch.equal(plan_panoramas(bank)(td)[keys.PLAN_PANO], out)


def test_the_bank_names_unknown_maps_and_nodes():
    bank = NodePanoramaBank({7: fake_map(3, 10)}, depth_scale=2.0)
    with pytest.raises(KeyError, match=r"maps \[5\] are not in the bank \[7\]"):
        bank.gather(torch.tensor([5]), torch.tensor([[0]]))
    with pytest.raises(IndexError, match="node ids 3 beyond"):
        bank.gather(torch.tensor([7]), torch.tensor([[3]]))
