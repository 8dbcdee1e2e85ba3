"""The end-to-end agents' encoders: instruction (embedding + LSTM), RGB and depth (small CNNs
trained from scratch: no pretrained ImageNet or depth weights can be downloaded here)."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn.utils.rnn import pack_padded_sequence, pad_packed_sequence


class InstructionEncoder(nn.Module):
    """``forward(tokens [B, L]) -> (outputs [B, L, D], summary [B, D], mask [B, L])``: an LSTM
    over the word embeddings (token 0 is padding). ``summary`` is the last hidden state (both
    directions' when bidirectional), ``D = hidden * (2 if bidirectional else 1)``."""

    def __init__(self, vocab_size: int, word_dim: int, hidden: int, bidirectional: bool):
        super().__init__()
        if vocab_size < 2:
            raise ValueError(f"InstructionEncoder: vocab_size={vocab_size} must be >= 2")
        self.embedding = nn.Embedding(vocab_size, word_dim, padding_idx=0)
        self.lstm = nn.LSTM(word_dim, hidden, batch_first=True, bidirectional=bidirectional)
        self.out_dim = hidden * (2 if bidirectional else 1)

    def forward(self, tokens: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        mask = tokens != 0
        lengths = mask.sum(-1).clamp(min=1)
        width = int(lengths.max())
        packed = pack_padded_sequence(
            self.embedding(tokens[:, :width]), lengths.cpu(), batch_first=True, enforce_sorted=False
        )
        out, (h_n, _) = self.lstm(packed)
        out, _ = pad_packed_sequence(out, batch_first=True, total_length=width)
        summary = h_n.transpose(0, 1).reshape(tokens.shape[0], -1)  # [B, layers*dirs*hidden]
        return out, summary, mask[:, :width]


class ViewEncoder(nn.Module):
    """``forward(images [N, H, W, C]) -> (feature_map [N, C', H', W'], vector [N, out_dim])``:
    stride-2 3x3 convolutions with ReLU, then a linear layer over the flattened map."""

    def __init__(
        self, in_channels: int, channels: tuple[int, ...], size: tuple[int, int], out_dim: int
    ):
        super().__init__()
        layers: list[nn.Module] = []
        for c_in, c_out in zip((in_channels, *channels), channels, strict=False):
            layers += [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.ReLU(inplace=True)]
        self.trunk = nn.Sequential(*layers)
        with torch.no_grad():
            shape = self.trunk(torch.zeros(1, in_channels, *size)).shape[1:]
        self.map_channels, self.map_size = shape[0], (shape[1], shape[2])
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(shape.numel(), out_dim), nn.ReLU())

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        fmap = self.trunk(images.permute(0, 3, 1, 2))
        return fmap, self.fc(fmap)
