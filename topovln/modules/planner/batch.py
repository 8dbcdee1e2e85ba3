"""The planner's padded inputs, read from a tensordict and checked once at the boundary."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase

from topovln import keys

PLAN_START = keys.PLAN_START
PLAN_TARGET = keys.EXPERT_PLAN
GOAL_NODES = keys.EXPERT_GOAL_NODES
NEXT_HOP = keys.EXPERT_NEXT_HOP

MAP_INPUT_KEYS = (
    keys.MAP_NODE_FEAT,
    keys.MAP_NODE_MASK,
    keys.MAP_EDGE_INDEX,
    keys.MAP_EDGE_CAT,
    keys.MAP_EDGE_MASK,
)
INSTR_INPUT_KEYS = (keys.INSTR_TOKENS, keys.INSTR_MASK)


@dataclass
class PlannerInputs:
    """One padded batch of maps, instructions and start nodes (B graphs of at most N nodes).

    node_feat float [B, N, F]; node_mask bool [B, N]; edge_index int64 [B, E, 2] (src, dst);
    edge_cat int64 [B, E]; edge_mask bool [B, E]; tokens int64 [B, L]; token_mask bool [B, L];
    start int64 [B].
    """

    node_feat: torch.Tensor
    node_mask: torch.Tensor
    edge_index: torch.Tensor
    edge_cat: torch.Tensor
    edge_mask: torch.Tensor
    tokens: torch.Tensor
    token_mask: torch.Tensor
    start: torch.Tensor

    @classmethod
    def from_tensordict(cls, td: TensorDictBase) -> PlannerInputs:
        """Read map and instruction keys and the start (PLAN_START, else PLAN_TARGET[:, 0])."""
        missing = [k for k in MAP_INPUT_KEYS + INSTR_INPUT_KEYS if k not in td.keys(True)]
        if missing:
            raise KeyError(f"PlannerInputs: tensordict lacks keys {missing}")
        if PLAN_START in td.keys(True):
            start = td.get(PLAN_START)
        elif PLAN_TARGET in td.keys(True):
            start = td.get(PLAN_TARGET)[:, 0]
        else:
            raise KeyError(f"PlannerInputs: tensordict needs {PLAN_START} or {PLAN_TARGET}")
        inputs = cls(*(td.get(k) for k in MAP_INPUT_KEYS + INSTR_INPUT_KEYS), start=start)
        inputs.validate()
        return inputs

    def is_start(self) -> torch.Tensor:
        """bool [B, N]: each sample's start node."""
        n = self.node_mask.shape[1]
        return torch.arange(n, device=self.start.device)[None] == self.start[:, None]

    def validate(self) -> None:
        """Raise ValueError naming the field when shapes, dtypes or indices are inconsistent."""
        b, n = self.node_mask.shape
        _expect(self.node_feat, "PlannerInputs.node_feat", torch.float32, (b, n, None))
        _expect(self.node_mask, "PlannerInputs.node_mask", torch.bool, (b, n))
        e = self.edge_mask.shape[-1]
        _expect(self.edge_mask, "PlannerInputs.edge_mask", torch.bool, (b, e))
        _expect(self.edge_index, "PlannerInputs.edge_index", torch.int64, (b, e, 2))
        _expect(self.edge_cat, "PlannerInputs.edge_cat", torch.int64, (b, e))
        _expect(self.token_mask, "PlannerInputs.token_mask", torch.bool, (b, None))
        _expect(self.tokens, "PlannerInputs.tokens", torch.int64, tuple(self.token_mask.shape))
        _expect(self.start, "PlannerInputs.start", torch.int64, (b,))
        if not self.node_mask.any(1).all():
            raise ValueError(
                f"PlannerInputs.node_mask: samples {_rows(~self.node_mask.any(1))} have no node"
            )
        if not self.token_mask.any(1).all():
            raise ValueError(
                f"PlannerInputs.token_mask: samples {_rows(~self.token_mask.any(1))} have no token"
            )
        if ((self.start < 0) | (self.start >= n)).any() or not self.node_mask.gather(
            1, self.start.clamp(0, n - 1)[:, None]
        ).all():
            raise ValueError(f"PlannerInputs.start={self.start.tolist()}: must index valid nodes")
        idx = self.edge_index[self.edge_mask]
        if idx.numel():
            rows = self.edge_mask.nonzero()[:, 0]
            in_range = ((idx >= 0) & (idx < n)).all(1)
            ok = in_range.clone()
            ok[in_range] = self.node_mask[rows[in_range, None], idx[in_range]].all(1)
            if not ok.all():
                raise ValueError(
                    "PlannerInputs.edge_index: valid edges of samples "
                    f"{sorted(set(rows[~ok].tolist()))} point at padded or out-of-range nodes"
                )


def target_path(td: TensorDictBase, node_mask: torch.Tensor) -> torch.Tensor:
    """PLAN_TARGET as int64 [B, T] (T = longest path), checked: valid nodes, then -1 padding."""
    if PLAN_TARGET not in td.keys(True):
        raise KeyError(f"teacher forcing needs the ground-truth path {PLAN_TARGET}")
    path = td.get(PLAN_TARGET)
    _expect(path, str(PLAN_TARGET), torch.int64, (node_mask.shape[0], None))
    valid = path >= 0
    if not valid[:, 0].all() or (valid[:, 1:] & ~valid[:, :-1]).any():
        raise ValueError(f"{PLAN_TARGET}: each row must be node ids followed only by -1 padding")
    if (path >= node_mask.shape[1]).any() or not node_mask.gather(1, path.clamp(min=0))[
        valid
    ].all():
        raise ValueError(f"{PLAN_TARGET}: path nodes must be valid nodes of their map")
    if PLAN_START in td.keys(True) and not torch.equal(td.get(PLAN_START), path[:, 0]):
        raise ValueError(f"{PLAN_START} differs from the first node of {PLAN_TARGET}")
    return path[:, : int(valid.sum(1).max())]


def path_goals(
    td: TensorDictBase, path: torch.Tensor, node_mask: torch.Tensor, goal_target: str
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """What a goal loss scores (`PlannerConfig.goal_target`): each path's last node (int64 [B])
    and, for "radius", the nodes near its goal (`goal_nodes`; None for "last_node")."""
    goal = path.gather(1, ((path >= 0).sum(1, keepdim=True) - 1)).squeeze(1)
    near = goal_nodes(td, node_mask, goal) if goal_target == "radius" else None
    return goal, near


def goal_nodes(td: TensorDictBase, node_mask: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """GOAL_NODES as bool [B, N], checked: on valid nodes only, each row holding its `goal`
    (the path's last node, int64 [B])."""
    if GOAL_NODES not in td.keys(True):
        raise KeyError(
            f"goal_target='radius' needs the nodes near each goal {GOAL_NODES} (planner data "
            "loaded with goal_nodes=True)"
        )
    near = td.get(GOAL_NODES)
    _expect(near, str(GOAL_NODES), torch.bool, tuple(node_mask.shape))
    if (near & ~node_mask).any() or not near.gather(1, goal[:, None]).all():
        raise ValueError(
            f"{GOAL_NODES}: rows must mark valid nodes, their path's last one included"
        )
    return near


def next_hops(td: TensorDictBase, node_mask: torch.Tensor) -> torch.Tensor:
    """NEXT_HOP as int64 [B, N, N], checked: -1 or a valid node of the row's map."""
    if NEXT_HOP not in td.keys(True):
        raise KeyError(
            f"recovery steps need the maps' shortest-path next hops {NEXT_HOP} (planner data "
            "loaded with next_hops=True)"
        )
    hop = td.get(NEXT_HOP)
    b, n = node_mask.shape
    _expect(hop, str(NEXT_HOP), torch.int64, (b, n, n))
    valid = hop >= 0
    if (
        (hop < -1).any()
        or (hop >= n).any()
        or not node_mask.gather(1, hop.clamp(min=0).flatten(1)).view(b, n, n)[valid].all()
    ):
        raise ValueError(f"{NEXT_HOP}: entries must be -1 or valid nodes of their map")
    return hop


def _expect(t: torch.Tensor, name: str, dtype: torch.dtype, shape: tuple[int | None, ...]) -> None:
    ok = t.dtype == dtype and t.dim() == len(shape)
    ok = ok and all(s is None or s == d for s, d in zip(shape, t.shape, strict=True))
    if not ok:
        want = "x".join("*" if s is None else str(s) for s in shape)
        raise ValueError(f"{name}: got {t.dtype} {tuple(t.shape)}, expected {dtype} [{want}]")


def _rows(bad: torch.Tensor) -> list[int]:
    return bad.nonzero()[:, 0].tolist()
