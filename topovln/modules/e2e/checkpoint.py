"""The trained end-to-end agent file: its config, the dataset vocabulary's digest and the
weights, beside the model so evaluation loads it without importing the training code.

Example:
    >>> config, model, meta = load_e2e("models/e2e/seq2seq.pt")  # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch
from torch import nn

from topovln.io import atomic_path
from topovln.modules.e2e.config import E2EConfig
from topovln.modules.e2e.models import build_e2e_model

KIND = "topovln-e2e-agent"


def save_e2e(path: Path, config: E2EConfig, model: nn.Module, meta: dict[str, Any]) -> Path:
    """Write the config, weights and ``meta`` (e.g. the vocabulary digest) atomically."""
    with atomic_path(path) as tmp:
        torch.save(
            {"kind": KIND, "config": asdict(config), "model": model.state_dict(), "meta": meta},
            tmp,
        )
    return path


def load_e2e(path: str | Path) -> tuple[E2EConfig, nn.Module, dict[str, Any]]:
    """(config, model in eval mode, meta) saved by :func:`save_e2e`."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such end-to-end agent checkpoint")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise ValueError(f"{path}: not a topovln end-to-end agent checkpoint ({e})") from None
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise ValueError(
            f"{path}: not a topovln end-to-end agent checkpoint (a controller or planner file?)"
        )
    raw = data["config"]
    config = E2EConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()})
    model = build_e2e_model(config)
    model.load_state_dict(data["model"])
    return config, model.eval(), data["meta"]
