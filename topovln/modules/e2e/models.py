"""VLN-CE's end-to-end agents: Seq2Seq and the cross-modal attention model (CMA).

Both map (egocentric RGB-D view, instruction, previous action, recurrent state) to action
logits with one signature, for a single step (T = 1, acting) or whole episodes (training)::

    logits [B, T, 4], state [B, S, hidden] = model(view [B, T, H, W, 4], tokens [B, L],
                                                    prev_action [B, T], state [B, S, hidden])

``view`` is RGB / 255 and depth / depth_scale (``egocentric_view``), ``prev_action`` -1 before
the first action, ``state`` zeros at an episode's start; ``S`` is ``config.state_layers``.

Example:
    >>> cfg = E2EConfig.preset("cpu", vocab_size=50)
    >>> model = build_e2e_model(cfg)
    >>> logits, state = model(torch.rand(2, 1, 32, 24, 4), torch.ones(2, 7, dtype=torch.long),
    ...                       torch.full((2, 1), -1), torch.zeros(2, 1, cfg.hidden))
    >>> logits.shape
    torch.Size([2, 1, 4])
"""

from __future__ import annotations

import math

import torch
from torch import nn

from topovln.modules.e2e.config import N_ACTIONS, E2EConfig
from topovln.modules.e2e.encoders import InstructionEncoder, ViewEncoder


class E2EAgentBase(nn.Module):
    """The encoders both agents share; subclasses combine them in ``forward``."""

    def __init__(self, config: E2EConfig, bidirectional: bool):
        super().__init__()
        if config.vocab_size < 2:
            raise ValueError(
                f"{type(self).__name__}: config.vocab_size={config.vocab_size}: set it to the "
                "dataset's vocabulary size"
            )
        self.config = config
        size = (config.pano_height, config.view_width)
        self.instruction = InstructionEncoder(
            config.vocab_size, config.word_dim, config.instr_hidden, bidirectional
        )
        self.rgb = ViewEncoder(3, config.rgb_channels, size, config.rgb_dim)
        self.depth = ViewEncoder(1, config.depth_channels, size, config.depth_dim)
        self.prev_action = nn.Embedding(N_ACTIONS + 1, config.prev_action_dim)  # id 4: none yet

    def encode_views(self, view: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """RGB and depth (feature maps [B*T, C, h, w], vectors [B, T, dim]) of views [B, T, ...]."""
        b, t = view.shape[:2]
        flat = view.reshape(b * t, *view.shape[2:])
        rgb_map, rgb = self.rgb(flat[..., :3])
        depth_map, depth = self.depth(flat[..., 3:])
        return rgb_map, rgb.reshape(b, t, -1), depth_map, depth.reshape(b, t, -1)

    def embed_prev(self, prev_action: torch.Tensor) -> torch.Tensor:
        return self.prev_action(torch.where(prev_action < 0, N_ACTIONS, prev_action))

    def check(self, view: torch.Tensor, state: torch.Tensor) -> None:
        cfg = self.config
        want = (cfg.pano_height, cfg.view_width, 4)
        if view.dim() != 5 or tuple(view.shape[2:]) != want:
            raise ValueError(
                f"{type(self).__name__}: expected views [B, T, {want[0]}, {want[1]}, 4], got "
                f"{tuple(view.shape)}"
            )
        if tuple(state.shape[1:]) != (cfg.state_layers, cfg.hidden):
            raise ValueError(
                f"{type(self).__name__}: expected a state [B, {cfg.state_layers}, {cfg.hidden}], "
                f"got {tuple(state.shape)}"
            )


class Seq2SeqAgent(E2EAgentBase):
    """VLN-CE's Seq2Seq: [instruction summary, RGB, depth, previous action] -> GRU -> action."""

    def __init__(self, config: E2EConfig):
        super().__init__(config, bidirectional=False)
        width = self.instruction.out_dim + config.rgb_dim + config.depth_dim
        self.gru = nn.GRU(width + config.prev_action_dim, config.hidden, batch_first=True)
        self.head = nn.Linear(config.hidden, N_ACTIONS)

    def forward(
        self,
        view: torch.Tensor,
        tokens: torch.Tensor,
        prev_action: torch.Tensor,
        state: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        self.check(view, state)
        _, summary, _ = self.instruction(tokens)
        _, rgb, _, depth = self.encode_views(view)
        t = view.shape[1]
        x = torch.cat(
            [summary[:, None].expand(-1, t, -1), rgb, depth, self.embed_prev(prev_action)], -1
        )
        out, h = self.gru(x, state.transpose(0, 1).contiguous())
        return self.head(out), h.transpose(0, 1)


def attend(query: torch.Tensor, keys: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """Scaled dot-product attention of queries [..., D] over keys = values [..., N, D]."""
    scores = (keys @ query.unsqueeze(-1)).squeeze(-1) / math.sqrt(query.shape[-1])
    if mask is not None:
        scores = scores.masked_fill(~mask, float("-inf"))
    return (scores.softmax(-1).unsqueeze(-2) @ keys).squeeze(-2)


class CMAAgent(E2EAgentBase):
    """VLN-CE's cross-modal attention agent: a state GRU over [RGB, depth, previous action];
    the state attends over the (bidirectional) instruction encoding; the attended instruction
    attends over the RGB and depth feature maps; a second GRU over [state, the three attended
    features, previous action] gives the action."""

    def __init__(self, config: E2EConfig):
        super().__init__(config, bidirectional=True)
        d_text = self.instruction.out_dim
        self.state_gru = nn.GRU(
            config.rgb_dim + config.depth_dim + config.prev_action_dim,
            config.hidden,
            batch_first=True,
        )
        self.text_query = nn.Linear(config.hidden, d_text)
        self.rgb_keys = nn.Linear(self.rgb.map_channels, config.rgb_dim)
        self.depth_keys = nn.Linear(self.depth.map_channels, config.depth_dim)
        self.rgb_query = nn.Linear(d_text, config.rgb_dim)
        self.depth_query = nn.Linear(d_text, config.depth_dim)
        width = config.hidden + d_text + config.rgb_dim + config.depth_dim
        self.compress = nn.Sequential(
            nn.Linear(width + config.prev_action_dim, config.hidden), nn.ReLU()
        )
        self.action_gru = nn.GRU(config.hidden, config.hidden, batch_first=True)
        self.head = nn.Linear(config.hidden + d_text, N_ACTIONS)

    def forward(
        self,
        view: torch.Tensor,
        tokens: torch.Tensor,
        prev_action: torch.Tensor,
        state: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        self.check(view, state)
        b, t = view.shape[:2]
        words, _, word_mask = self.instruction(tokens)  # [B, L, D]
        rgb_map, rgb, depth_map, depth = self.encode_views(view)
        prev = self.embed_prev(prev_action)
        s1, h1 = self.state_gru(
            torch.cat([rgb, depth, prev], -1), state[:, 0][None].contiguous()
        )  # [B, T, hidden]
        text = attend(self.text_query(s1), words[:, None].expand(-1, t, -1, -1), word_mask[:, None])

        def spatial(fmap: torch.Tensor, proj: nn.Linear) -> torch.Tensor:
            return proj(fmap.flatten(2).transpose(1, 2)).reshape(b, t, -1, proj.out_features)

        rgb_ctx = attend(self.rgb_query(text), spatial(rgb_map, self.rgb_keys), None)
        depth_ctx = attend(self.depth_query(text), spatial(depth_map, self.depth_keys), None)
        x = self.compress(torch.cat([s1, text, rgb_ctx, depth_ctx, prev], -1))
        s2, h2 = self.action_gru(x, state[:, 1][None].contiguous())
        logits = self.head(torch.cat([s2, text], -1))
        return logits, torch.stack([h1[0], h2[0]], dim=1)


def build_e2e_model(config: E2EConfig) -> Seq2SeqAgent | CMAAgent:
    """The agent of ``config.variant``."""
    return {"seq2seq": Seq2SeqAgent, "cma": CMAAgent}[config.variant](config)
