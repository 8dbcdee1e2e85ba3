"""DAgger checkpoints: the training state of the last finished iteration, and the trained model.

``<state_dir>/checkpoint.pt`` (torch, written atomically) holds the model, optimiser, loss RNG,
torch RNG, iteration history and the buffer's length and write count; the samples themselves
stay in ``<state_dir>/buffer`` (the replay buffer's memmap storage, whose metadata
``buffer.dumps`` rewrites first; C_high's plan panoramas in ``<state_dir>/buffer/panoramas``).
``<state_dir>/controller.pt`` holds what evaluation needs: the controller config and the C_high
weights (``topovln.modules.controller.checkpoint``).

Example:
    >>> cfg, c_high = load_controller("runs/controller_dagger-.../controller.pt")
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torchrl.data import ReplayBuffer

from topovln.io import atomic_path
from topovln.modules.controller.checkpoint import load_controller, save_controller

__all__ = [
    "BUFFER",
    "CHECKPOINT",
    "PANORAMAS",
    "CONTROLLER",
    "load_checkpoint",
    "load_controller",
    "save_checkpoint",
    "save_controller",
]

CHECKPOINT = "checkpoint.pt"
CONTROLLER = "controller.pt"
BUFFER = "buffer"
PANORAMAS = "panoramas"  # C_high's plan panoramas, under BUFFER (topovln.train.panoramas)


def save_checkpoint(state_dir: Path, state: dict[str, Any], buffer: ReplayBuffer) -> Path:
    """Write the buffer metadata, then the training state (the commit point)."""
    buffer.dumps(state_dir / BUFFER)
    path = state_dir / CHECKPOINT
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
    return path


def load_checkpoint(state_dir: Path) -> dict[str, Any] | None:
    """The training state saved in ``state_dir``, or None when there is none yet."""
    path = Path(state_dir) / CHECKPOINT
    if not path.exists():
        return None
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # a foreign or truncated file
        raise ValueError(f"{path}: not a topovln DAgger checkpoint ({e})") from None
