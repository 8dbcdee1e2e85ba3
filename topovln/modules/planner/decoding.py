"""Plan decoding: greedy (batched) and beam search for the cmtp variants, the optional
connection of a decoded plan's off-edge hops, shortest paths to a scored goal node (the GNN
baseline's plans, and the cmtp variants' with goal_decoding), and the reranking of a goal
head's best nodes by the step model (goal_decoding with goal_candidates > 1), or the goal
re-scored after every hop (goal_decoding with goal_replan).

A plan is int64 [B, max_steps + 1]: the start node, then one node per step, -1 after the end.
The stop action ends a plan without adding a node; cmtp_ns never stops and runs max_steps.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import networkx as nx
import torch

from topovln.modules.planner.actions import action_log_probs, choose_actions

if TYPE_CHECKING:
    from topovln.modules.planner.cmtp import CMTP, Context


def greedy_decode(
    model: CMTP, context: Context, start: torch.Tensor, max_steps: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Greedy plans and lengths; one forward per step over the samples not yet stopped."""
    b = start.shape[0]
    plan = start.new_full((b, max_steps + 1), -1)
    plan[:, 0] = start
    length = start.new_ones(b)
    active = torch.arange(b, device=start.device)
    for step in range(max_steps):
        prefix = plan[active, : step + 1]
        out = model.step(context.select(active), prefix)
        action = choose_actions(
            model.config.variant, out.node_logits, out.stop_logit, prefix[:, -1]
        )
        go = action < out.node_logits.shape[1]
        plan[active[go], step + 1] = action[go]
        length[active[go]] += 1
        active = active[go]
        if active.numel() == 0:
            break
    return plan, length


def beam_search(
    model: CMTP, context: Context, start: torch.Tensor, max_steps: int, beam_width: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """The most probable plan per sample among `beam_width` hypotheses (sum of log-probs).

    Samples are searched one at a time; a hypothesis ends on the stop action or after max_steps
    nodes. The search ends early once a finished plan scores at least the best live one (scores
    only fall). There is no length normalisation.
    """
    b = start.shape[0]
    plan = start.new_full((b, max_steps + 1), -1)
    length = start.new_zeros(b)
    for i in range(b):
        nodes = _beam_one(
            model, context.select(start.new_tensor([i])), start[i], max_steps, beam_width
        )
        plan[i, : len(nodes)] = nodes
        length[i] = len(nodes)
    return plan, length


def _beam_one(
    model: CMTP, context: Context, start: torch.Tensor, max_steps: int, beam_width: int
) -> torch.Tensor:
    live = start.reshape(1, 1)  # [k, t]: live hypotheses
    scores = torch.zeros(1, device=start.device)
    finished: list[tuple[float, torch.Tensor]] = []
    for _ in range(max_steps):
        rows = torch.zeros(live.shape[0], dtype=torch.long, device=start.device)
        out = model.step(context.select(rows), live)
        lp = action_log_probs(model.config.variant, out.node_logits, out.stop_logit, live[:, -1])
        total = (scores[:, None] + lp).flatten()
        top, idx = total.topk(min(beam_width, total.numel()))
        n_actions = lp.shape[1]
        keep = top > -torch.inf
        top, idx = top[keep], idx[keep]
        hyp, action = idx // n_actions, idx % n_actions
        stop = action == n_actions - 1
        finished += [(float(sc), live[h]) for sc, h in zip(top[stop], hyp[stop], strict=True)]
        live = torch.cat([live[hyp[~stop]], action[~stop, None]], 1)
        scores = top[~stop]
        if live.shape[0] == 0 or (finished and max(f[0] for f in finished) >= scores.max()):
            break
    finished += [(float(sc), h) for sc, h in zip(scores, live, strict=True)]
    return max(finished, key=lambda f: f[0])[1]


def connect_hops(
    plan: torch.Tensor,
    length: torch.Tensor,
    edge_index: torch.Tensor,
    edge_mask: torch.Tensor,
    max_steps: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Plans whose hops between nodes no edge joins become fewest-hop paths over the edges.

    plan int64 [B, max_steps + 1] and length [B] as decoded; edge_index int64 [B, E, 2] (directed
    i -> j) with edge_mask bool [B, E]. A hop with no path stays as it is; a repeated node (a
    hop onto itself) is dropped; plans are cut to max_steps + 1 nodes.

    Example:
        >>> plan, length = torch.tensor([[0, 2, -1]]), torch.tensor([2])
        >>> edges, mask = torch.tensor([[[0, 1], [1, 2]]]), torch.tensor([[True, True]])
        >>> connect_hops(plan, length, edges, mask, 2)[0].tolist()
        [[0, 1, 2]]
    """
    out = torch.full_like(plan, -1)
    new_length = torch.zeros_like(length)
    for i in range(plan.shape[0]):
        nodes = plan[i, : int(length[i])].tolist()
        graph = nx.DiGraph(edge_index[i][edge_mask[i]].tolist())
        path = nodes[:1]
        for a, b in zip(nodes[:-1], nodes[1:], strict=True):
            try:  # an edge a -> b is its own fewest-hop path; a -> a is [a]
                path += nx.shortest_path(graph, a, b)[1:]
            except (nx.NetworkXNoPath, nx.NodeNotFound):
                path.append(b)
        path = path[: max_steps + 1]
        out[i, : len(path)] = torch.tensor(path, dtype=plan.dtype)
        new_length[i] = len(path)
    return out, new_length


def goal_plans(
    goal_logits: torch.Tensor,
    start: torch.Tensor,
    edge_index: torch.Tensor,
    edge_mask: torch.Tensor,
    max_steps: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Fewest-hop plans from each start to its best-scoring reachable node, and their lengths.

    goal_logits float [B, N] (-inf at padding); start int64 [B]; edge_index int64 [B, E, 2]
    (directed i -> j) with edge_mask bool [B, E]. Plans are int64 [B, max_steps + 1], -1 padded,
    cut to max_steps + 1 nodes; they come back on `start`'s device.

    Example:
        >>> logits = torch.tensor([[0.0, 1.0, 5.0]])
        >>> edges, mask = torch.tensor([[[0, 1], [1, 2]]]), torch.tensor([[True, True]])
        >>> goal_plans(logits, torch.tensor([0]), edges, mask, 20)[0][0, :4].tolist()
        [0, 1, 2, -1]
    """
    logits, edges, edge_mask = goal_logits.cpu(), edge_index.cpu(), edge_mask.cpu()
    b = logits.shape[0]
    plan = torch.full((b, max_steps + 1), -1, dtype=torch.long)
    length = torch.zeros(b, dtype=torch.long)
    for i, first in enumerate(start.tolist()):  # one device-to-host copy, not one a sample
        nodes = shortest_plan(edges[i][edge_mask[i]], first, logits[i])[: max_steps + 1]
        plan[i, : len(nodes)] = torch.tensor(nodes)
        length[i] = len(nodes)
    return plan.to(start.device), length.to(start.device)


def shortest_plan(edges: torch.Tensor, start: int, goal_logits: torch.Tensor) -> list[int]:
    """Fewest-hop path from `start` to the highest-scoring node reachable over directed `edges`."""
    return candidate_plans(edge_graph(edges, start), start, goal_logits, 1)[0]


def edge_graph(edges: torch.Tensor, start: int) -> nx.DiGraph:
    """The directed graph of `edges` (int64 [E, 2]), with `start` in it even without an edge."""
    graph = nx.DiGraph()
    graph.add_node(start)
    graph.add_edges_from(edges.tolist())
    return graph


def candidate_plans(
    graph: nx.DiGraph, start: int, goal_logits: torch.Tensor, k: int
) -> list[list[int]]:
    """Fewest-hop paths in `graph` from `start` to the `k` highest-scoring nodes reachable from
    it (fewer where fewer are reachable), best first; `start` itself is a candidate."""
    reachable = torch.tensor(sorted(nx.descendants(graph, start) | {start}))
    scores = goal_logits[reachable]
    best = reachable[scores.topk(min(k, len(reachable))).indices]
    return [nx.shortest_path(graph, start, int(goal)) for goal in best]


def reranked_goal_plans(
    model: CMTP,
    context: Context,
    goal_logits: torch.Tensor,
    start: torch.Tensor,
    edge_index: torch.Tensor,
    edge_mask: torch.Tensor,
    max_steps: int,
    k: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Like `goal_plans`, but the plan is the best of the fewest-hop paths to the goal head's
    `k` best reachable nodes, each scored by the goal head's log-probability of its end node
    plus the step model's log-probability of the path (every hop, then stopping at its end;
    no stop term for a path cut at max_steps + 1 nodes): both of CMTP's heads have their say,
    a product of the two experts.
    """
    goal_lp = torch.log_softmax(goal_logits, 1).cpu()
    edges, mask = edge_index.cpu(), edge_mask.cpu()
    paths: list[list[int]] = []
    owner: list[int] = []  # the sample of each candidate path
    for i, first in enumerate(start.tolist()):
        graph = edge_graph(edges[i][mask[i]], first)
        for nodes in candidate_plans(graph, first, goal_lp[i], k):
            paths.append(nodes[: max_steps + 1])
            owner.append(i)
    lengths = torch.tensor([len(p) for p in paths])
    padded = torch.full((len(paths), int(lengths.max())), -1, dtype=torch.long)
    for c, nodes in enumerate(paths):
        padded[c, : len(nodes)] = torch.tensor(nodes)
    owners = torch.tensor(owner)
    score = goal_lp[owners, padded.gather(1, (lengths - 1)[:, None]).squeeze(1)]
    n_nodes = goal_logits.shape[1]
    width = padded.shape[1]
    for t in range(1, width + 1):  # the action after each t-node prefix: its next node, or stop
        rows = ((lengths > t) | ((lengths == t) & (t <= max_steps))).nonzero().squeeze(1)
        if rows.numel() == 0:  # only paths cut at max_steps + 1 nodes reach this length
            continue
        prefix = padded[rows, :t].to(start.device)
        out = model.step(context.select(owners[rows].to(start.device)), prefix)
        lp = action_log_probs(model.config.variant, out.node_logits, out.stop_logit, prefix[:, -1])
        following = padded[rows, min(t, width - 1)]
        action = torch.where(lengths[rows] > t, following, n_nodes)
        score[rows] += lp.cpu().gather(1, action[:, None]).squeeze(1)
    b = start.shape[0]
    plan = torch.full((b, max_steps + 1), -1, dtype=torch.long)
    length = torch.zeros(b, dtype=torch.long)
    for i in range(b):
        mine = (owners == i).nonzero().squeeze(1)
        c = int(mine[score[mine].argmax()])
        plan[i, : int(lengths[c])] = padded[c, : int(lengths[c])]
        length[i] = lengths[c]
    return plan.to(start.device), length.to(start.device)


def replanned_goal_plans(
    model: CMTP,
    context: Context,
    start: torch.Tensor,
    edge_index: torch.Tensor,
    edge_mask: torch.Tensor,
    max_steps: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Plans that re-score the goal after every hop: each step, the goal head reads the plan so
    far and the plan takes one edge along the fewest-hop path to its best reachable node; it
    stops where that node is its last one, where the next hop would revisit one of its nodes,
    or after max_steps hops. Every prefix stays on the edges, as the goal head's training
    prefixes (ground-truth paths) do.
    """
    edges, mask = edge_index.cpu(), edge_mask.cpu()
    graphs = [edge_graph(edges[i][mask[i]], first) for i, first in enumerate(start.tolist())]
    b = start.shape[0]
    plan = torch.full((b, max_steps + 1), -1, dtype=torch.long)
    plan[:, 0] = start.cpu()
    length = torch.ones(b, dtype=torch.long)
    active = list(range(b))
    for step in range(max_steps):
        rows = torch.tensor(active, device=start.device)
        prefix = plan[active, : step + 1].to(start.device)
        goal_logits = model.step(context.select(rows), prefix).goal_logits.cpu()
        going = []
        for j, i in enumerate(active):
            nodes = plan[i, : step + 1].tolist()
            path = candidate_plans(graphs[i], nodes[-1], goal_logits[j], 1)[0]
            if len(path) > 1 and path[1] not in nodes:
                plan[i, step + 1] = path[1]
                length[i] += 1
                going.append(i)
        active = going
        if not active:
            break
    return plan.to(start.device), length.to(start.device)
