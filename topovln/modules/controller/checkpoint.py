"""The trained controller file: its config and C_high's weights, beside the model so agents and
evaluation load it without importing the training code.

Example:
    >>> cfg, c_high = load_controller("runs/controller_dagger-.../controller.pt")  # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import torch

from topovln.io import atomic_path
from topovln.modules.controller.config import ControllerConfig
from topovln.modules.controller.heads import HighLevelController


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
