"""Graph network (Battaglia et al. 2018) over padded topological maps.

The padded batch is flattened to its valid nodes and edges once; every MLP then runs on those flat
rows, so padding never enters a sum or a BatchNorm statistic, and the output is scattered back to
[B, N, D] with zeros at padded nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from topovln.modules.planner.config import PlannerConfig


def mlp(in_dim: int, hidden: int, out_dim: int, n_layers: int) -> nn.Sequential:
    """`n_layers` Linear layers; BatchNorm1d + ReLU after every one but the last."""
    dims = [in_dim] + [hidden] * (n_layers - 1) + [out_dim]
    layers: list[nn.Module] = []
    for i in range(n_layers):
        layers.append(nn.Linear(dims[i], dims[i + 1]))
        if i < n_layers - 1:
            layers += [nn.BatchNorm1d(dims[i + 1]), nn.ReLU()]
    return nn.Sequential(*layers)


@dataclass
class FlatGraph:
    """The valid part of a padded batch: node rows, edge endpoints as node-row indices."""

    node_graph: torch.Tensor  # int64 [Nv]: graph of each valid node
    edge_graph: torch.Tensor  # int64 [Ev]: graph of each valid edge
    src: torch.Tensor  # int64 [Ev]: node row of each edge's source
    dst: torch.Tensor  # int64 [Ev]: node row of each edge's destination
    node_mask: torch.Tensor  # bool [B, N]: where the node rows go back to
    n_graphs: int

    @classmethod
    def from_padded(
        cls, node_mask: torch.Tensor, edge_index: torch.Tensor, edge_mask: torch.Tensor
    ) -> FlatGraph:
        b, n = node_mask.shape
        row_of = torch.cumsum(node_mask.flatten(), 0) - 1  # padded (graph, node) -> node row
        graph_of_edge = edge_mask.nonzero()[:, 0]
        ends = edge_index[edge_mask] + graph_of_edge[:, None] * n
        return cls(
            node_graph=node_mask.nonzero()[:, 0],
            edge_graph=graph_of_edge,
            src=row_of[ends[:, 0]],
            dst=row_of[ends[:, 1]],
            node_mask=node_mask,
            n_graphs=b,
        )

    def scatter_nodes(self, v: torch.Tensor) -> torch.Tensor:
        """Node rows [Nv, D] back to padded [B, N, D], zeros at padded nodes."""
        out = v.new_zeros(*self.node_mask.shape, v.shape[-1])
        out[self.node_mask] = v
        return out


def _sum_by(values: torch.Tensor, index: torch.Tensor, size: int) -> torch.Tensor:
    return values.new_zeros(size, values.shape[-1]).index_add_(0, index, values)


class GNBlock(nn.Module):
    """One full GN block: edges, then nodes (sum of incoming edges), then the global feature."""

    def __init__(
        self,
        dims_in: tuple[int, int, int],
        dims_out: tuple[int, int, int],
        hidden: int,
        n_layers: int,
        update_global: bool,
    ) -> None:
        super().__init__()
        (v_in, e_in, u_in), (v_out, e_out, u_out) = dims_in, dims_out
        self.phi_e = mlp(e_in + 2 * v_in + u_in, hidden, e_out, n_layers)
        self.phi_v = mlp(v_in + e_out + u_in, hidden, v_out, n_layers)
        # The last block's global output would feed nothing, so it has no phi_u.
        self.phi_u = mlp(u_in + v_out + e_out, hidden, u_out, n_layers) if update_global else None

    def forward(
        self, v: torch.Tensor, e: torch.Tensor, u: torch.Tensor, g: FlatGraph
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        e_new = self.phi_e(torch.cat([e, v[g.src], v[g.dst], u[g.edge_graph]], -1))
        incoming = _sum_by(e_new, g.dst, v.shape[0])
        v_new = self.phi_v(torch.cat([v, incoming, u[g.node_graph]], -1))
        if self.phi_u is None:
            return v_new, e_new, None
        nodes = _sum_by(v_new, g.node_graph, g.n_graphs)
        edges = _sum_by(e_new, g.edge_graph, g.n_graphs)
        return v_new, e_new, self.phi_u(torch.cat([u, nodes, edges], -1))


class GNN(nn.Module):
    """Sequential GN blocks from node features and edge categories to node features [B, N, D].

    Example:
        >>> cfg = PlannerConfig.preset("cpu")
        >>> gnn = GNN(cfg).eval()
        >>> out = gnn(torch.randn(2, 5, 128), torch.ones(2, 5, dtype=torch.bool),
        ...           torch.tensor([[[0, 1]], [[1, 2]]]), torch.tensor([[3], [7]]),
        ...           torch.ones(2, 1, dtype=torch.bool))
        >>> tuple(out.shape)
        (2, 5, 128)
    """

    def __init__(self, config: PlannerConfig, learned_global: bool = True) -> None:
        super().__init__()
        c = config
        self.input_proj = (
            nn.Linear(c.node_feat_dim, c.gnn_node_dim)
            if c.node_feat_dim != c.gnn_node_dim
            else nn.Identity()
        )
        # nn.Identity at 0 keeps the RNG stream (and so every earlier run) unchanged.
        p = c.node_feat_dropout
        self.feat_drop = nn.Dropout(p) if p else nn.Identity()
        self.edge_embed = nn.Embedding(c.n_edge_cat, c.gnn_edge_in_dim)
        # Without it the caller supplies the global feature (the GNN baseline's instruction).
        self.global_embed = nn.Parameter(torch.randn(c.gnn_global_dim)) if learned_global else None
        self.blocks = nn.ModuleList()
        for k in range(c.gnn_blocks):
            last = k == c.gnn_blocks - 1
            self.blocks.append(
                GNBlock(
                    (
                        c.gnn_node_dim,
                        c.gnn_edge_in_dim if k == 0 else c.gnn_edge_dim,
                        c.gnn_global_dim,
                    ),
                    (c.gnn_out_dim if last else c.gnn_node_dim, c.gnn_edge_dim, c.gnn_global_dim),
                    c.gnn_hidden,
                    c.gnn_mlp_layers,
                    update_global=not last,
                )
            )

    def embed_nodes(self, node_feat: torch.Tensor) -> torch.Tensor:
        """Input node features [..., F] in the GNN's node width."""
        return self.input_proj(node_feat)

    def forward(
        self,
        node_feat: torch.Tensor,
        node_mask: torch.Tensor,
        edge_index: torch.Tensor,
        edge_cat: torch.Tensor,
        edge_mask: torch.Tensor,
        global_feat: torch.Tensor | None = None,
        node_offset: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Output node features [B, N, gnn_out_dim]; zeros at padded nodes.

        `global_feat` [B, gnn_global_dim] is required exactly when the GNN has no learned global
        embedding; `node_offset` [B, N, gnn_node_dim] is added to the projected node features.
        """
        b = node_mask.shape[0]
        if self.training and b < 2:
            raise ValueError(
                f"GNN: training needs >= 2 graphs per batch (the global update's BatchNorm sees "
                f"one row per graph), got {b}"
            )
        if (global_feat is None) != (self.global_embed is not None):
            raise ValueError("GNN: pass global_feat exactly when built with learned_global=False")
        cats = edge_cat[edge_mask]
        n_cat = self.edge_embed.num_embeddings
        if cats.numel() and (cats.min() < 0 or cats.max() >= n_cat):
            raise ValueError(
                f"GNN: edge categories span {cats.min().item()}..{cats.max().item()}, "
                f"expected 0..{n_cat - 1} (n_edge_cat)"
            )
        g = FlatGraph.from_padded(node_mask, edge_index, edge_mask)
        v = self.embed_nodes(self.feat_drop(node_feat))
        if node_offset is not None:
            v = v + node_offset
        v = v[node_mask]
        e = self.edge_embed(cats)
        u = self.global_embed.expand(b, -1) if global_feat is None else global_feat
        for block in self.blocks:
            v, e, u = block(v, e, u, g)
        return g.scatter_nodes(v)
