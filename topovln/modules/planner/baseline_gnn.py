"""GNN baseline: classify the goal node, then plan the shortest path to it.

The instruction goes through the language encoder, is mean-pooled over its valid tokens and
projected to the GNN's global feature; a learned embedding added to the start node's projected
feature marks the start. Plans are fewest-hop paths over the directed edges, restricted to goals
reachable from the start, and cut to max_steps + 1 nodes like every planner's plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from torch import nn

from topovln.modules.planner.batch import PlannerInputs, path_goals, target_path
from topovln.modules.planner.config import PlannerConfig
from topovln.modules.planner.decoding import goal_plans
from topovln.modules.planner.gnn import GNN
from topovln.modules.planner.loss import Means, goal_hits, goal_loss
from topovln.modules.planner.transformer import LanguageEncoder, mean_pool


@dataclass
class GoalOutput:
    """Goal classification of a batch with ground-truth paths."""

    loss: torch.Tensor  # scalar: loss_terms.value()
    # scalar: share of samples whose top node is the path's last node (goal_target "radius":
    # one of the nodes near the goal)
    accuracy: torch.Tensor
    loss_terms: Means  # the loss as totals and counts (what data-parallel training reduces)
    accuracy_terms: Means  # the accuracy likewise
    goal_logits: torch.Tensor  # float [B, N], -inf at padded nodes
    target: torch.Tensor  # int64 [B]: the path's last node


class GNNPlanner(nn.Module):
    """GNN goal classifier with an instruction-conditioned global feature.

    Example:
        >>> model = GNNPlanner(PlannerConfig.preset("cpu", variant="gnn")).eval()
        >>> # logits = model(inputs); nodes, length = model.plan(inputs)
    """

    def __init__(self, config: PlannerConfig) -> None:
        super().__init__()
        if config.variant != "gnn":
            raise ValueError(f"GNNPlanner: config.variant={config.variant!r}, expected 'gnn'")
        c = self.config = config
        self.language = LanguageEncoder(c)
        self.to_global = nn.Linear(c.d_model, c.gnn_global_dim)
        self.start_embed = nn.Parameter(torch.randn(c.gnn_node_dim))
        self.gnn = GNN(c, learned_global=False)
        self.head = nn.Linear(c.gnn_out_dim, 1)

    def forward(self, inputs: PlannerInputs) -> torch.Tensor:
        """Goal logits [B, N], -inf at padded nodes."""
        pooled = mean_pool(self.language(inputs.tokens, inputs.token_mask), inputs.token_mask)
        nodes = self.gnn(
            inputs.node_feat,
            inputs.node_mask,
            inputs.edge_index,
            inputs.edge_cat,
            inputs.edge_mask,
            global_feat=self.to_global(pooled),
            node_offset=inputs.is_start()[..., None] * self.start_embed,
        )
        return self.head(nodes).squeeze(-1).masked_fill(~inputs.node_mask, -torch.inf)

    def forward_teacher_forced(
        self,
        batch: TensorDictBase,
        prefixes: int = 0,
        draw: torch.Tensor | None = None,
        deviate: torch.Tensor | None = None,
    ) -> GoalOutput:
        """Goal loss against the last node of the ground-truth path ("expert", "plan"), or the
        nodes near the goal ("expert", "goal_nodes") with goal_target "radius"; one prediction
        per episode, so `prefixes`, `draw` and `deviate` (CMTP's step sampling and recovery
        steps) do not apply."""
        inputs = PlannerInputs.from_tensordict(batch)
        path = target_path(batch, inputs.node_mask)
        goal, near = path_goals(batch, path, inputs.node_mask, self.config.goal_target)
        logits = self(inputs)
        loss, hits = goal_loss(logits, goal, near), goal_hits(logits, goal, near)
        return GoalOutput(
            loss=loss.value(),
            accuracy=hits.value(),
            loss_terms=loss,
            accuracy_terms=hits,
            goal_logits=logits,
            target=goal,
        )

    @torch.no_grad()
    def plan(
        self, inputs: PlannerInputs, max_steps: int | None = None, beam_width: int | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Shortest-path plans [B, max_steps + 1] (-1 padded) to the best reachable goal; lengths.

        `beam_width` is accepted for a common planner interface and must be None or 1.
        """
        if beam_width not in (None, 1):
            raise ValueError(
                f"GNNPlanner.plan: beam_width={beam_width!r}; the baseline has no beam"
            )
        max_steps = self.config.max_steps if max_steps is None else max_steps
        return goal_plans(
            self(inputs), inputs.start, inputs.edge_index, inputs.edge_mask, max_steps
        )
