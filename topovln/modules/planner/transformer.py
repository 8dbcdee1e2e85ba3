"""LXMERT-style transformer parts: post-LN sub-layers, single-modality and cross-modal encoders.

Masks follow the planner's convention, True = valid token (``scaled_dot_product_attention``'s
boolean ``attn_mask`` convention too). Self-attention over map tokens may take an additive
``logit_bias`` [B, H, S, S] on its logits (the planner's graph-aware attention).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from topovln.modules.planner.config import PlannerConfig


class Attention(nn.Module):
    """Multi-head attention through ``F.scaled_dot_product_attention`` (fused kernels where the
    device has them), with ``nn.MultiheadAttention``'s parameters (``in_proj_weight``,
    ``in_proj_bias``, ``out_proj``), so its checkpoints load unchanged. Dropout on the attention
    probabilities while training, as LXMERT."""

    def __init__(self, d_model: int, n_heads: int, dropout: float) -> None:
        super().__init__()
        if d_model % n_heads:
            raise ValueError(f"Attention: d_model={d_model} is not a multiple of n_heads={n_heads}")
        self.n_heads, self.dropout = n_heads, dropout
        self.in_proj_weight = nn.Parameter(torch.empty(3 * d_model, d_model))
        self.in_proj_bias = nn.Parameter(torch.zeros(3 * d_model))
        self.out_proj = nn.Linear(d_model, d_model)
        nn.init.xavier_uniform_(self.in_proj_weight)
        nn.init.zeros_(self.out_proj.bias)

    def _heads(self, x: torch.Tensor) -> torch.Tensor:
        b, n, d = x.shape
        return x.view(b, n, self.n_heads, d // self.n_heads).transpose(1, 2)

    def forward(
        self,
        x: torch.Tensor,
        context: torch.Tensor,
        context_mask: torch.Tensor,
        need_weights: bool = False,
        logit_bias: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(out [B, S, d], per-head weights [B, H, S, T] with ``need_weights``, else None);
        ``context_mask`` [B, T] is True at valid context tokens; ``logit_bias`` [B, H, S, T]
        (or None) is added to the attention logits."""
        d = x.shape[-1]
        w, bias = self.in_proj_weight, self.in_proj_bias
        if x is context:
            q, k, v = F.linear(x, w, bias).split(d, dim=-1)
        else:
            q = F.linear(x, w[:d], bias[:d])
            k, v = F.linear(context, w[d:], bias[d:]).split(d, dim=-1)
        q, k, v = self._heads(q), self._heads(k), self._heads(v)
        mask = context_mask[:, None, None, :]
        if logit_bias is not None:  # a float attn_mask is added to the logits
            mask = logit_bias.masked_fill(~mask, -torch.inf)
        weights = None
        if need_weights:
            scores = (q @ k.transpose(-1, -2)) / math.sqrt(q.shape[-1])
            if logit_bias is None:
                weights = scores.masked_fill(~mask, -torch.inf).softmax(-1)
            else:
                weights = (scores + mask).softmax(-1)
            out = F.dropout(weights, self.dropout, self.training) @ v
        else:
            p = self.dropout if self.training else 0.0
            out = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=p)
        out = out.transpose(1, 2).reshape(x.shape)
        return self.out_proj(out), weights


class AttentionSublayer(nn.Module):
    """LayerNorm(x + Dropout(Attn(x, context, context))); ``attention_dropout`` (None: as
    ``dropout``) drops attention probabilities."""

    def __init__(
        self, d_model: int, n_heads: int, dropout: float, attention_dropout: float | None = None
    ) -> None:
        super().__init__()
        p_attn = dropout if attention_dropout is None else attention_dropout
        self.attn = Attention(d_model, n_heads, p_attn)
        self.drop = nn.Dropout(dropout)
        self.norm = nn.LayerNorm(d_model)

    def forward(
        self,
        x: torch.Tensor,
        context: torch.Tensor,
        context_mask: torch.Tensor,
        need_weights: bool = False,
        logit_bias: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """`need_weights` also returns per-head weights [B, H, len(x), len(context)]."""
        out, weights = self.attn(x, context, context_mask, need_weights, logit_bias)
        return self.norm(x + self.drop(out)), weights


class FeedForwardSublayer(nn.Module):
    """LayerNorm(x + Dropout(W2 GELU(W1 x)))."""

    def __init__(self, d_model: int, d_ff: int, dropout: float) -> None:
        super().__init__()
        self.ff = nn.Sequential(nn.Linear(d_model, d_ff), nn.GELU(), nn.Linear(d_ff, d_model))
        self.drop = nn.Dropout(dropout)
        self.norm = nn.LayerNorm(d_model)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm(x + self.drop(self.ff(x)))


class EncoderLayer(nn.Module):
    """Single-modality layer: self-attention, then feed-forward."""

    def __init__(
        self,
        d_model: int,
        n_heads: int,
        d_ff: int,
        dropout: float,
        attention_dropout: float | None = None,
    ) -> None:
        super().__init__()
        self.self_attn = AttentionSublayer(d_model, n_heads, dropout, attention_dropout)
        self.ff = FeedForwardSublayer(d_model, d_ff, dropout)

    def forward(
        self, x: torch.Tensor, mask: torch.Tensor, logit_bias: torch.Tensor | None = None
    ) -> torch.Tensor:
        return self.ff(self.self_attn(x, x, mask, logit_bias=logit_bias)[0])


class Encoder(nn.Module):
    """A stack of single-modality layers."""

    def __init__(
        self,
        n_layers: int,
        d_model: int,
        n_heads: int,
        d_ff: int,
        dropout: float,
        attention_dropout: float | None = None,
    ):
        super().__init__()
        self.layers = nn.ModuleList(
            EncoderLayer(d_model, n_heads, d_ff, dropout, attention_dropout)
            for _ in range(n_layers)
        )

    def forward(
        self, x: torch.Tensor, mask: torch.Tensor, logit_bias: torch.Tensor | None = None
    ) -> torch.Tensor:
        for layer in self.layers:
            x = layer(x, mask, logit_bias)
        return x


def mean_pool(tokens: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of tokens [B, L, d] over their valid positions (mask bool [B, L]): [B, d]."""
    weight = mask.to(tokens.dtype)[..., None]
    return (tokens * weight).sum(1) / weight.sum(1)


class LanguageEncoder(nn.Module):
    """LayerNorm(WordEmbed(w_i) + IdxEmbed(i)), then self-attention layers: [B, L, d_model]."""

    def __init__(self, config: PlannerConfig) -> None:
        super().__init__()
        c = config
        self.max_len = c.max_instr_len
        self.word = nn.Embedding(c.vocab_size, c.d_model, padding_idx=0)
        self.index = nn.Embedding(c.max_instr_len, c.d_model)
        self.norm = nn.LayerNorm(c.d_model)
        self.drop = nn.Dropout(c.dropout)
        self.encoder = Encoder(
            c.lang_layers, c.d_model, c.n_heads, c.d_ff, c.dropout, c.attention_dropout
        )

    def forward(self, tokens: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        length = tokens.shape[1]
        if length > self.max_len:
            raise ValueError(
                f"LanguageEncoder: instructions of {length} tokens exceed "
                f"max_instr_len={self.max_len}"
            )
        if tokens.numel() and (tokens.min() < 0 or tokens.max() >= self.word.num_embeddings):
            raise ValueError(
                f"LanguageEncoder: token ids span {tokens.min().item()}..{tokens.max().item()}, "
                f"expected 0..{self.word.num_embeddings - 1} (vocab_size)"
            )
        idx = torch.arange(length, device=tokens.device)
        h = self.drop(self.norm(self.word(tokens) + self.index(idx)))
        return self.encoder(h, mask)


class CrossModalLayer(nn.Module):
    """LXMERT cross-modal layer: cross-attention both ways, self-attention, feed-forward.

    As in LXMERT's code, one cross-attention sub-layer (shared weights) serves both directions,
    and both directions read the layer's inputs. With `update_lang=False` (the last layer, whose
    language output would feed nothing) only the map stream is computed.
    """

    def __init__(
        self,
        d_model: int,
        n_heads: int,
        d_ff: int,
        dropout: float,
        update_lang: bool = True,
        attention_dropout: float | None = None,
    ) -> None:
        super().__init__()
        p = attention_dropout
        self.cross = AttentionSublayer(d_model, n_heads, dropout, p)
        self.map_self = AttentionSublayer(d_model, n_heads, dropout, p)
        self.map_ff = FeedForwardSublayer(d_model, d_ff, dropout)
        self.lang_self = AttentionSublayer(d_model, n_heads, dropout, p) if update_lang else None
        self.lang_ff = FeedForwardSublayer(d_model, d_ff, dropout) if update_lang else None

    def forward(
        self,
        lang: torch.Tensor,
        lang_mask: torch.Tensor,
        nodes: torch.Tensor,
        node_mask: torch.Tensor,
        need_weights: bool = False,
        node_bias: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """Updated (lang, nodes) and, with `need_weights`, map -> language weights [B, H, S, L].

        Without a language stream the returned language tokens are the input ones. `node_bias`
        [B, H, S, S] is added to the map self-attention's logits.
        """
        nodes_x, weights = self.cross(nodes, lang, lang_mask, need_weights=need_weights)
        nodes_x = self.map_ff(self.map_self(nodes_x, nodes_x, node_mask, logit_bias=node_bias)[0])
        if self.lang_self is None or self.lang_ff is None:
            return lang, nodes_x, weights
        lang_x, _ = self.cross(lang, nodes, node_mask)
        lang_x = self.lang_ff(self.lang_self(lang_x, lang_x, lang_mask)[0])
        return lang_x, nodes_x, weights


class CrossModalEncoder(nn.Module):
    """A stack of cross-modal layers; keeps the first layer's map -> language attention."""

    def __init__(
        self,
        n_layers: int,
        d_model: int,
        n_heads: int,
        d_ff: int,
        dropout: float,
        attention_dropout: float | None = None,
    ):
        super().__init__()
        self.layers = nn.ModuleList(
            CrossModalLayer(d_model, n_heads, d_ff, dropout, i < n_layers - 1, attention_dropout)
            for i in range(n_layers)
        )

    def forward(
        self,
        lang: torch.Tensor,
        lang_mask: torch.Tensor,
        nodes: torch.Tensor,
        node_mask: torch.Tensor,
        return_attention: bool = False,
        node_bias: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Map tokens [B, S, d] and, with `return_attention`, layer-1 weights [B, H, S, L];
        `node_bias` [B, H, S, S] joins every layer's map self-attention logits."""
        attention = None
        for i, layer in enumerate(self.layers):
            lang, nodes, weights = layer(
                lang, lang_mask, nodes, node_mask, return_attention and i == 0, node_bias
            )
            attention = weights if i == 0 else attention
        return nodes, attention
