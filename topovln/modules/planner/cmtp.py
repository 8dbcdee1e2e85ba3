"""Cross-modal transformer planner (CMTP) and its stop variants: one forward = one plan step.

The GNN and the language encoder do not depend on the plan so far; `encode` runs them once and
`step` runs the map encoder, cross-modal layers and head for any number of plan prefixes.

Design choices the paper leaves open:
- The map input is LayerNorm(GNN node feature + trajectory position embedding); a node visited
  more than once carries the position of its latest visit. Row 0 of the table is E_NT.
  With hop_bins > 0 or turn_embedding (additions to the paper), embeddings of each node's
  relation to the plan's last node (hop distance; turn and edge length) join the sum.
- With graph_attention_bins > 0 (an addition to the paper: Graphormer's spatial encoding, as
  DUET's graph-aware attention), every map self-attention adds a learned per-head bias indexed
  by the fewest-hop distance from query node to key node (one table shared by the layers, zero at
  initialisation; pairs with [STOP] have their own entry).
- With instruction_global (an addition to the paper), the GNN's global feature is the pooled
  instruction (as in the GNN baseline) instead of a learned vector; with start_marker (also an
  addition), a learned vector is added to the start node's GNN input, as the baseline's is;
  with goal_prior (also an addition), the goal head adds a linear score of the GNN's nodes
  (filled from a baseline's head by init_encoders) to its own, which starts at zero.
- The [STOP] token (cmtp, cmtp_bce) is a learned vector appended to the map sequence before the
  map encoder, so it attends to the map there and to the instruction in the cross-modal layers.
- With neighbours_only, cmtp_r may also repeat its last node (its stop action) and cmtp_ns
  may repeat it only where it has no out-edge, so every step has an allowed action.
- cmtp scores [STOP] with the node head (softmax over N + 1 tokens); cmtp_bce reads a separate
  sigmoid logit from the [STOP] token through its own linear head.
- With goal_loss_weight > 0 (an addition to the paper), a second linear head scores every node
  token as the path's goal (its last node, or with goal_target "radius" any node near the
  goal) at every step; training reads it, and decoding with goal_decoding (the shortest path
  to its choice after the first step).
- With recovery_loss_weight > 0 (an addition to the paper), training also runs one step from
  each prefix that a mistake of the model's own (sampled, or greedy with recovery_actions)
  leaves off the path (DAgger's expert labels from the map's shortest paths):
  `CMTP.forward_teacher_forced`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from torch import nn

from topovln.maps.reachability import DISTANCE_BINS, N_DIRECTIONS
from topovln.modules.planner import decoding
from topovln.modules.planner.actions import action_log_probs, choose_actions
from topovln.modules.planner.batch import (
    PlannerInputs,
    goal_nodes,
    next_hops,
    path_goals,
    target_path,
)
from topovln.modules.planner.config import PlannerConfig
from topovln.modules.planner.gnn import GNN
from topovln.modules.planner.loss import Means, goal_loss, mean_of, step_loss
from topovln.modules.planner.transformer import (
    CrossModalEncoder,
    Encoder,
    LanguageEncoder,
    mean_pool,
)

# What a GNN baseline and a CMTP with instruction_global and start_marker (and goal_prior) share:
# CMTP's attribute -> the baseline's.
ENCODER_PARTS = {
    "language": "language",
    "to_global": "to_global",
    "start_embed": "start_embed",
    "gnn": "gnn",
    "goal_prior": "head",
}


@dataclass
class Context:
    """What `step` needs from one encoding, one row per plan prefix."""

    nodes: torch.Tensor  # float [K, N, d]: GNN node features
    node_mask: torch.Tensor  # bool [K, N]
    lang: torch.Tensor  # float [K, L, d]: encoded instruction
    lang_mask: torch.Tensor  # bool [K, L]
    # int8 [K, N, N]: category (0..23) of edge i -> j, -1 where there is none; built when
    # neighbours_only, hop_bins, turn_embedding or graph_attention_bins need it
    edges: torch.Tensor | None
    # int16 [K, N, N]: fewest hops i -> j, clipped at max(hop_bins, graph_attention_bins); built
    # when either is > 0
    hops: torch.Tensor | None
    # float [K, H, S, S]: the map self-attention's logit bias (graph_attention_bins), the same at
    # every plan step, so built once per encoding
    attention_bias: torch.Tensor | None

    def select(self, rows: torch.Tensor) -> Context:
        """The context of batch rows `rows` (int64 [K'], repeats allowed)."""
        return Context(
            **{
                f.name: None if (v := getattr(self, f.name)) is None else v[rows]
                for f in fields(self)
            }
        )


@dataclass
class StepOutput:
    """Scores of the next plan step for K prefixes."""

    node_logits: torch.Tensor  # float [K, N]: -inf at padded nodes (and non-neighbours)
    stop_logit: torch.Tensor | None  # float [K]; None for cmtp_r, cmtp_ns
    attention: torch.Tensor | None  # float [K, H, S, L]: layer-1 map -> language (S = N [+1 STOP])
    goal_logits: torch.Tensor | None = None  # float [K, N] (goal_loss_weight > 0): -inf at padding


@dataclass
class TeacherForcedOutput:
    """All steps of the ground-truth paths, padded to [B, T] (T = longest path)."""

    loss: torch.Tensor  # scalar: loss_terms.value()
    accuracy: torch.Tensor  # scalar: share of steps whose greedy action is the target
    loss_terms: Means  # the loss as totals and counts (what data-parallel training reduces)
    accuracy_terms: Means  # the accuracy likewise
    node_logits: torch.Tensor  # float [B, T, N]; step s predicts what follows path[:, :s + 1]
    stop_logit: torch.Tensor | None  # float [B, T]
    target: torch.Tensor  # int64 [B, T]: target action (N = stop), -1 at padded steps
    step_mask: torch.Tensor  # bool [B, T]
    recovery_steps: int = 0  # steps trained from off-path prefixes (recovery_loss_weight > 0)


def hop_distances(adjacency: torch.Tensor, bins: int) -> torch.Tensor:
    """Fewest-hop distances over directed edges between every pair of nodes: int64 [K, N, N].

    adjacency: bool [K, N, N] (adjacency[k, i, j] = edge i -> j). Entry [k, i, j] is the exact
    distance from i to j below `bins`, `bins` for farther or unreachable pairs (breadth-first from
    every node at once, `bins` - 1 frontier expansions, so the cost does not grow with the map's
    diameter).

    Example:
        >>> a = torch.zeros(1, 3, 3, dtype=torch.bool); a[0, 0, 1] = a[0, 1, 2] = True
        >>> hop_distances(a, 4)[0].tolist()
        [[0, 1, 2], [4, 0, 1], [4, 4, 0]]
    """
    k, n, _ = adjacency.shape
    reached = torch.eye(n, dtype=torch.bool, device=adjacency.device).expand(k, n, n)
    hops = torch.full((k, n, n), bins, dtype=torch.int64, device=adjacency.device)
    hops[reached] = 0
    frontier, edges = reached, adjacency.float()
    for h in range(1, bins):
        frontier = (torch.bmm(frontier.float(), edges) > 0) & ~reached
        hops[frontier] = h
        reached = reached | frontier
    return hops


N_DISTANCE_BINS = len(DISTANCE_BINS) + 1
# 0: the last node; 1 + turn * N_DISTANCE_BINS + distance bin for its out-neighbours (turn 0..7,
# or N_DIRECTIONS without a previous hop); the last id for every other node.
N_TURN_IDS = 2 + (N_DIRECTIONS + 1) * N_DISTANCE_BINS


def turn_ids(edges: torch.Tensor, last: torch.Tensor, prev: torch.Tensor) -> torch.Tensor:
    """Each node's relation to a plan's last hop prev -> last: int64 [K, N] in [0, N_TURN_IDS).

    edges: int8 [K, N, N] edge categories (direction bin * N_DISTANCE_BINS + distance bin, -1
    for none); last, prev: int64 [K] (prev -1 at the plan's start). An out-neighbour j of `last`
    gets 1 + turn * N_DISTANCE_BINS + distance bin of last -> j, where turn is the direction bin
    of last -> j minus that of prev -> last (mod N_DIRECTIONS), or N_DIRECTIONS when there is no
    previous hop (the start, or prev -> last is no edge); `last` gets 0; every other node
    N_TURN_IDS - 1.

    Example:
        >>> e = torch.full((1, 3, 3), -1, dtype=torch.int8)
        >>> e[0, 0, 1], e[0, 1, 2] = 0, 6  # east 0-2 m, then north 0-2 m (a left turn)
        >>> turn_ids(e, torch.tensor([1]), torch.tensor([0])).tolist()
        [[28, 0, 7]]
    """
    rows = torch.arange(last.shape[0], device=last.device)
    out = edges[rows, last].long()  # [K, N]
    into = edges[rows, prev.clamp(min=0), last].long().masked_fill(prev < 0, -1)  # [K]
    turn = (out // N_DISTANCE_BINS - into[:, None] // N_DISTANCE_BINS) % N_DIRECTIONS
    turn = turn.masked_fill(into[:, None] < 0, N_DIRECTIONS)
    ids = torch.where(out >= 0, 1 + turn * N_DISTANCE_BINS + out % N_DISTANCE_BINS, N_TURN_IDS - 1)
    ids[rows, last] = 0
    return ids


class CMTP(nn.Module):
    """The cross-modal transformer planner for variants cmtp, cmtp_bce, cmtp_r and cmtp_ns.

    Example:
        >>> model = CMTP(PlannerConfig.preset("cpu")).eval()
        >>> # out = model.forward_teacher_forced(batch); nodes, length = model.plan(inputs)
    """

    def __init__(self, config: PlannerConfig) -> None:
        super().__init__()
        if config.variant == "gnn":
            raise ValueError("CMTP: config.variant='gnn' is the GNN baseline (GNNPlanner)")
        c = self.config = config
        self.gnn = GNN(c, learned_global=not c.instruction_global)
        self.language = LanguageEncoder(c)
        self.to_global = nn.Linear(c.d_model, c.gnn_global_dim) if c.instruction_global else None
        self.start_embed = nn.Parameter(torch.randn(c.gnn_node_dim)) if c.start_marker else None
        self.traj_pos = nn.Embedding(c.n_traj_positions + 1, c.d_model)
        self.hop_embed = nn.Embedding(c.hop_bins + 1, c.d_model) if c.hop_bins else None
        self.turn_embed = nn.Embedding(N_TURN_IDS, c.d_model) if c.turn_embedding else None
        # ids 0..bins: hop distance (bins: farther or unreachable); bins + 1: a pair with [STOP]
        g = c.graph_attention_bins
        self.graph_bias = nn.Embedding(g + 2, c.n_heads) if g else None
        for table in (self.turn_embed, self.graph_bias):  # zero: training starts from the paper
            if table is not None:
                nn.init.zeros_(table.weight)
        self.map_norm = nn.LayerNorm(c.d_model)
        self.map_drop = nn.Dropout(c.dropout)
        self.stop_token = nn.Parameter(torch.randn(c.d_model)) if c.has_stop_token else None
        dims = (c.d_model, c.n_heads, c.d_ff, c.dropout, c.attention_dropout)
        self.map_encoder = Encoder(c.map_layers, *dims)
        self.cross = CrossModalEncoder(c.cross_layers, *dims)
        self.head = nn.Linear(c.d_model, 1)
        self.stop_head = nn.Linear(c.d_model, 1) if c.variant == "cmtp_bce" else None
        self.goal_head = nn.Linear(c.d_model, 1) if c.goal_loss_weight else None
        self.goal_prior = nn.Linear(c.gnn_out_dim, 1) if c.goal_prior else None
        if self.goal_prior is not None:  # the goal is the prior's until training corrects it
            nn.init.zeros_(self.goal_head.weight), nn.init.zeros_(self.goal_head.bias)
        self.encoders_frozen = False

    def encoder_parts(self) -> dict[str, str]:
        """This CMTP's parts that a GNN baseline's weights fill: attribute -> baseline's name."""
        return {
            mine: theirs
            for mine, theirs in ENCODER_PARTS.items()
            if getattr(self, mine) is not None
        }

    def load_encoders(self, baseline: Mapping[str, torch.Tensor], where: str) -> None:
        """Start the language encoder, instruction projection, start marker and GNN (and with
        goal_prior the prior's head) from a GNN baseline's weights (`baseline`: its state dict,
        read from `where`), which have the same modules when this CMTP has instruction_global
        and start_marker (an addition to the paper, where every planner trains from scratch)."""
        c = self.config
        if not (c.instruction_global and c.start_marker):
            raise ValueError(
                f"{where}: a GNN baseline's encoders fit a CMTP built with "
                "planner.instruction_global=true and planner.start_marker=true"
            )
        for mine, theirs in self.encoder_parts().items():
            part = {
                k[len(theirs) :].lstrip("."): v
                for k, v in baseline.items()
                if k.split(".")[0] == theirs
            }
            try:
                if mine == "start_embed":
                    with torch.no_grad():
                        self.start_embed.copy_(part[""])
                else:
                    getattr(self, mine).load_state_dict(part)
            except (KeyError, RuntimeError) as e:
                raise ValueError(
                    f"{where}: its {theirs!r} does not fit this planner (a GNN baseline's weights "
                    f"of the same GNN and language sizes were expected): {str(e).splitlines()[0]}"
                ) from e

    def freeze_encoders(self) -> None:
        """Train only what follows the GNN: the encoders (and a goal prior) get no gradients
        and stay in eval mode (BatchNorm keeps its statistics) through `train()`."""
        for name in self.encoder_parts():
            getattr(self, name).requires_grad_(False)
        self.encoders_frozen = True
        self.train(self.training)

    def train(self, mode: bool = True) -> CMTP:
        super().train(mode)
        if self.encoders_frozen:
            for name in self.encoder_parts():
                part = getattr(self, name)
                if isinstance(part, nn.Module):
                    part.eval()
        return self

    def encode(self, inputs: PlannerInputs) -> Context:
        """Run the GNN and the language encoder once per batch."""
        lang = self.language(inputs.tokens, inputs.token_mask)
        global_feat = None
        if self.to_global is not None:
            global_feat = self.to_global(mean_pool(lang, inputs.token_mask))
        offset = None
        if self.start_embed is not None:
            offset = inputs.is_start()[..., None] * self.start_embed
        nodes = self.gnn(
            inputs.node_feat,
            inputs.node_mask,
            inputs.edge_index,
            inputs.edge_cat,
            inputs.edge_mask,
            global_feat=global_feat,
            node_offset=offset,
        )
        edges = hops = None
        c = self.config
        hop_clip = max(c.hop_bins, c.graph_attention_bins)
        if c.neighbours_only or c.turn_embedding or hop_clip:
            b, n = inputs.node_mask.shape
            edges = torch.full((b, n, n), -1, dtype=torch.int8, device=nodes.device)
            rows = inputs.edge_mask.nonzero()[:, 0]
            ends = inputs.edge_index[inputs.edge_mask]
            edges[rows, ends[:, 0], ends[:, 1]] = inputs.edge_cat[inputs.edge_mask].to(torch.int8)
        if hop_clip:
            hops = hop_distances(edges >= 0, hop_clip).to(torch.int16)
        bias = self._graph_bias(hops) if self.graph_bias is not None else None
        return Context(nodes, inputs.node_mask, lang, inputs.token_mask, edges, hops, bias)

    def step(
        self, context: Context, prefix: torch.Tensor, return_attention: bool = False
    ) -> StepOutput:
        """Scores of the node after each plan prefix (int64 [K, T], start first, -1 padded)."""
        k, n = context.node_mask.shape
        if prefix.shape[1] > self.config.n_traj_positions:
            raise ValueError(
                f"CMTP.step: plan prefix of {prefix.shape[1]} nodes exceeds "
                f"n_traj_positions={self.config.n_traj_positions}"
            )
        on_path = prefix >= 0
        position = torch.arange(1, prefix.shape[1] + 1, device=prefix.device).expand_as(prefix)
        pos_ids = prefix.new_zeros(k, n).scatter_reduce(
            1, prefix.clamp(min=0), position * on_path, reduce="amax"
        )
        length = on_path.sum(1, keepdim=True)
        last = prefix.gather(1, (length - 1).clamp(min=0)).squeeze(1)
        rows = torch.arange(k, device=prefix.device)
        x = context.nodes + self.traj_pos(pos_ids)
        if self.hop_embed is not None:
            x = x + self.hop_embed(context.hops[rows, last].long().clamp(max=self.config.hop_bins))
        if self.turn_embed is not None:
            prev = prefix.gather(1, (length - 2).clamp(min=0)).squeeze(1)
            prev = prev.masked_fill(length.squeeze(1) < 2, -1)
            x = x + self.turn_embed(turn_ids(context.edges, last, prev))
        x = self.map_drop(self.map_norm(x))
        mask = context.node_mask
        if self.stop_token is not None:
            x = torch.cat([x, self.stop_token.expand(k, 1, -1)], 1)
            mask = torch.cat([mask, mask.new_ones(k, 1)], 1)
        bias = context.attention_bias
        x = self.map_encoder(x, mask, bias)
        x, attention = self.cross(context.lang, context.lang_mask, x, mask, return_attention, bias)
        logits = self.head(x).squeeze(-1)
        allowed = context.node_mask
        if self.config.neighbours_only:
            neighbours = context.edges[rows, last] >= 0
            # cmtp_r stops by repeating its last node; cmtp_ns may only wait at a dead end.
            if self.config.variant == "cmtp_r":
                neighbours[rows, last] = True
            elif self.config.variant == "cmtp_ns":
                neighbours[rows, last] |= ~neighbours.any(1)
            allowed = allowed & neighbours
        node_logits = logits[:, :n].masked_fill(~allowed, -torch.inf)
        if self.stop_head is not None:
            stop_logit = self.stop_head(x[:, n]).squeeze(-1)
        else:
            stop_logit = logits[:, n] if self.stop_token is not None else None
        goal_logits = None
        if self.goal_head is not None:
            goal_logits = self.goal_head(x[:, :n]).squeeze(-1)
            if self.goal_prior is not None:
                goal_logits = goal_logits + self.goal_prior(context.nodes).squeeze(-1)
            goal_logits = goal_logits.masked_fill(~context.node_mask, -torch.inf)
        return StepOutput(node_logits, stop_logit, attention, goal_logits)

    def _graph_bias(self, hops: torch.Tensor) -> torch.Tensor:
        """Per-head attention bias float [K, H, S, S] from pairwise hops int16 [K, N, N]."""
        g = self.config.graph_attention_bins
        ids = hops.long().clamp(max=g)
        if self.stop_token is not None:  # the [STOP] token's row and column
            ids = nn.functional.pad(ids, (0, 1, 0, 1), value=g + 1)
        return self.graph_bias(ids).permute(0, 3, 1, 2)

    def forward(
        self, inputs: PlannerInputs, prefix: torch.Tensor, return_attention: bool = False
    ) -> StepOutput:
        """One plan step for one prefix [B, T] per sample (encode + step)."""
        return self.step(self.encode(inputs), prefix, return_attention)

    def forward_teacher_forced(
        self,
        batch: TensorDictBase,
        prefixes: int = 0,
        draw: torch.Tensor | None = None,
        deviate: torch.Tensor | None = None,
    ) -> TeacherForcedOutput:
        """The steps of the ground-truth paths (key ("expert", "plan")) in one batched pass.

        Step s of a path of T nodes sees the prefix path[:s + 1] and targets path[s + 1], or the
        stop action at s = T - 1 (cmtp, cmtp_bce, cmtp_r). cmtp_ns has no stop step: T - 1 steps.
        Every step runs the whole map and cross-modal stack (the trajectory positions change the
        map input), so `prefixes` > 0 runs only that many steps of each path, drawn uniformly
        without replacement (torch's RNG): an unbiased estimate of each path's mean step loss at
        about prefixes / T of the cost. 0 runs every step. `draw` (float [B, >= T], uniform)
        are the random keys that pick them (each path's `prefixes` lowest, so a key below 0
        always picks its step); None draws them here. A trainer that shards a batch over
        ranks draws them for the whole batch and passes each rank its rows, so the steps
        trained do not depend on the number of ranks.

        With config.recovery_loss_weight > 0, in training mode, each trained step also draws the
        model's next action from its own distribution (`deviate`, float [B, >= T] uniform, by
        inverse CDF; None draws here), or takes its most likely one (recovery_actions "greedy",
        `deviate` unread); where that is a node other than the target, the prefix
        extended by it is trained once more, its target the expert's action there (stop where
        the node is near the goal, keys.EXPERT_GOAL_NODES; else the next node of the map's
        shortest path to the path's last node, keys.EXPERT_NEXT_HOP); that step loss joins at
        the weight. The goal loss reads the ground-truth prefixes only.
        """
        inputs = PlannerInputs.from_tensordict(batch)
        b, n = inputs.node_mask.shape
        path = target_path(batch, inputs.node_mask)
        length = (path >= 0).sum(1)
        t_max = path.shape[1]
        n_steps = length - 1 if self.config.variant == "cmtp_ns" else length
        steps = torch.arange(t_max, device=path.device)
        step_mask = steps[None] < n_steps[:, None]
        if prefixes and prefixes < t_max:
            draw = torch.rand(b, t_max) if draw is None else draw[:, :t_max]
            draw = draw.to(path.device).masked_fill(~step_mask, 2.0)
            rank = draw.argsort(1).argsort(1)
            step_mask = step_mask & (rank < prefixes)
        row, s = step_mask.nonzero().unbind(1)
        prefix = path[row].masked_fill(steps[None] > s[:, None], -1)
        context = self.encode(inputs)
        out = self.step(context.select(row), prefix)
        nxt = path[row, (s + 1).clamp(max=t_max - 1)]
        target = torch.where(s == length[row] - 1, n, nxt)
        last = path[row, s]
        variant = self.config.variant
        if self.config.neighbours_only:
            lp = action_log_probs(variant, out.node_logits, out.stop_logit, last)
            bad = lp.gather(1, target[:, None]).squeeze(1) == -torch.inf
            if bad.any():
                raise ValueError(
                    f"CMTP.forward_teacher_forced: with neighbours_only, the target of (sample, "
                    f"step) {torch.stack([row, s], 1)[bad].tolist()} is no out-neighbour of its "
                    "last node"
                )
        loss = step_loss(
            variant, out.node_logits, out.stop_logit, last, target, self.config.stop_bce_weight
        )
        if out.goal_logits is not None:  # every step also scores the path's goal
            goal, near = path_goals(batch, path, inputs.node_mask, self.config.goal_target)
            goal_terms = goal_loss(out.goal_logits, goal[row], None if near is None else near[row])
            loss = loss.plus(goal_terms, self.config.goal_loss_weight)
        recovery_steps = 0
        if self.training and self.config.recovery_loss_weight:
            terms, recovery_steps = self._recovery_loss(
                batch, context, path, (row, s, prefix, target), out, deviate
            )
            loss = loss.plus(terms, self.config.recovery_loss_weight)
        hits = mean_of(
            (choose_actions(variant, out.node_logits, out.stop_logit, last) == target).float()
        )
        node_logits = out.node_logits.new_full((b, t_max, n), -torch.inf)
        node_logits[row, s] = out.node_logits
        stop_logit = None
        if out.stop_logit is not None:
            stop_logit = out.stop_logit.new_zeros(b, t_max)
            stop_logit[row, s] = out.stop_logit
        padded_target = path.new_full((b, t_max), -1)
        padded_target[row, s] = target
        return TeacherForcedOutput(
            loss=loss.value(),
            accuracy=hits.value(),
            loss_terms=loss,
            accuracy_terms=hits,
            node_logits=node_logits,
            stop_logit=stop_logit,
            target=padded_target,
            step_mask=step_mask,
            recovery_steps=recovery_steps,
        )

    def _recovery_loss(
        self,
        batch: TensorDictBase,
        context: Context,
        path: torch.Tensor,
        steps: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor],
        out: StepOutput,
        deviate: torch.Tensor | None,
    ) -> tuple[Means, int]:
        """The recovery steps' loss and their number (`forward_teacher_forced`); `steps` are
        the trained steps' (row, step, prefix, target)."""
        row, s, prefix, target = steps
        c, n = self.config, context.node_mask.shape[1]
        last = path[row, s]
        with torch.no_grad():  # the model's own next action: greedy, or by inverse CDF
            if c.recovery_actions == "greedy":
                action = choose_actions(c.variant, out.node_logits, out.stop_logit, last)
            else:
                cdf = action_log_probs(c.variant, out.node_logits, out.stop_logit, last).exp()
                cdf = cdf.cumsum(1)
                u = torch.rand(len(row)) if deviate is None else deviate[row.cpu(), s.cpu()]
                u = (u.to(cdf.device) * cdf[:, -1])[:, None]
                action = torch.searchsorted(cdf, u, right=True).squeeze(1).clamp(max=n)
        goal = path_goals(batch, path, context.node_mask, "last_node")[0]  # [B]
        near = goal_nodes(batch, context.node_mask, goal)
        node = action.clamp(max=n - 1)
        hop = next_hops(batch, context.node_mask)[row, node, goal[row]]
        expert = torch.where(near[row, node], n, hop)
        keep = (action < n) & (action != target) & (expert >= 0)
        keep &= s + 2 <= c.n_traj_positions
        if c.variant == "cmtp_ns":  # it never stops: no step to learn where stopping is right
            keep &= expert < n
        k = int(keep.sum())
        if not k:  # the same terms as with rows: data-parallel ranks reduce them by position
            stop = None if out.stop_logit is None else out.stop_logit[:0]
            empty = (out.node_logits[:0], stop, last[:0], target[:0], c.stop_bce_weight)
            return step_loss(c.variant, *empty), 0
        off = F.pad(prefix[keep], (0, 1), value=-1)[:, : int(s[keep].max()) + 2]
        off[torch.arange(k, device=off.device), s[keep] + 1] = node[keep]
        rec = self.step(context.select(row[keep]), off)
        terms = step_loss(
            c.variant, rec.node_logits, rec.stop_logit, node[keep], expert[keep], c.stop_bce_weight
        )
        return terms, k

    @torch.no_grad()
    def plan(
        self, inputs: PlannerInputs, max_steps: int | None = None, beam_width: int | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Plans int64 [B, max_steps + 1] (start first, -1 padded) and lengths int64 [B].

        Defaults come from the config; beam_width 1 decodes greedily, connect_hops then joins
        off-edge hops along the edges (`decoding.connect_hops`); goal_decoding plans the
        shortest path to the goal head's node instead (`decoding.goal_plans`; with
        goal_candidates > 1 the best of the paths to its best nodes by both heads,
        `decoding.reranked_goal_plans`; with goal_replan the goal re-scored after every hop,
        `decoding.replanned_goal_plans`). Call `.eval()` first.
        """
        max_steps = self.config.max_steps if max_steps is None else max_steps
        beam_width = self.config.beam_width if beam_width is None else beam_width
        context = self.encode(inputs)
        if self.config.goal_replan:  # validated: only with goal_decoding
            return decoding.replanned_goal_plans(
                self, context, inputs.start, inputs.edge_index, inputs.edge_mask, max_steps
            )
        if self.config.goal_decoding:  # the goal head's scores after the one-node prefix
            goal_logits = self.step(context, inputs.start[:, None]).goal_logits
            if self.config.goal_candidates > 1:
                return decoding.reranked_goal_plans(
                    self,
                    context,
                    goal_logits,
                    inputs.start,
                    inputs.edge_index,
                    inputs.edge_mask,
                    max_steps,
                    self.config.goal_candidates,
                )
            return decoding.goal_plans(
                goal_logits, inputs.start, inputs.edge_index, inputs.edge_mask, max_steps
            )
        if beam_width == 1:
            plan, length = decoding.greedy_decode(self, context, inputs.start, max_steps)
        else:
            plan, length = decoding.beam_search(self, context, inputs.start, max_steps, beam_width)
        if self.config.connect_hops:
            plan, length = decoding.connect_hops(
                plan.cpu(), length.cpu(), inputs.edge_index.cpu(), inputs.edge_mask.cpu(), max_steps
            )
            plan, length = plan.to(inputs.start.device), length.to(inputs.start.device)
        return plan, length
