"""DAgger checkpoints: the training state of the last finished iteration, and the trained model.

``<state_dir>/checkpoint.pt`` (torch, written atomically) holds the model, optimiser, loss RNG,
torch RNG, iteration history and the buffer's length and write count; the samples themselves
stay in ``<state_dir>/buffer`` (the replay buffer's memmap storage, whose metadata
``buffer.dumps`` rewrites first). ``<state_dir>/controller.pt`` holds what evaluation needs: the
controller config and the C_high weights.

Example:
    >>> cfg, c_high = load_controller("runs/controller_dagger-.../controller.pt")
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch
from torchrl.data import ReplayBuffer

from topovln.io import atomic_path
from topovln.modules.controller import ControllerConfig, HighLevelController

CHECKPOINT = "checkpoint.pt"
CONTROLLER = "controller.pt"
BUFFER = "buffer"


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


def save_controller(path: Path, config: ControllerConfig, c_high: HighLevelController) -> Path:
    """Write the controller config and C_high weights (atomically)."""
    with atomic_path(path) as tmp:
        torch.save({"config": asdict(config), "model": c_high.state_dict()}, tmp)
    return path


def load_controller(path: str | Path) -> tuple[ControllerConfig, HighLevelController]:
    """The controller config and C_high (in eval mode) saved by :func:`save_controller`."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such controller checkpoint")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
        config = ControllerConfig(**data["config"])
    except Exception as e:
        raise ValueError(f"{path}: not a topovln controller checkpoint ({e})") from None
    c_high = HighLevelController(config)
    c_high.load_state_dict(data["model"])
    return config, c_high.eval()
