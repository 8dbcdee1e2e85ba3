"""Torch devices from config strings: "auto" (CUDA when available, else the CPU), "cpu", "cuda",
"cuda:1", ...; every training and evaluation loop reads its ``device`` field through these.

Example:
    >>> resolve_device("cpu")
    device(type='cpu')
    >>> resolve_device("auto").type in ("cpu", "cuda")
    True
"""

from __future__ import annotations

import torch

AUTO = "auto"


def check_device(config: object, name: str = "device") -> None:
    """A ``ValueError`` naming ``config``'s field ``name`` unless it is "auto" or a torch device."""
    value = getattr(config, name)
    if value == AUTO:
        return
    try:
        torch.device(value)
    except (RuntimeError, TypeError) as e:
        raise ValueError(
            f"{type(config).__name__}.{name}={value!r}: expected 'auto' or a torch device such "
            "as 'cpu', 'cuda' or 'cuda:1'"
        ) from e


def resolve_device(value: str) -> torch.device:
    """The device ``value`` names; "auto" is the current CUDA device when one is available.
    A CUDA device asked for on a machine without one is a ``ValueError``, not a crash later."""
    if value == AUTO:
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(value)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device={value!r}: this machine has no CUDA device (use 'auto' or 'cpu')")
    return device


def make_deterministic(device: torch.device) -> None:
    """Bit-for-bit repeatable training on the CPU at any thread count: torch's deterministic
    kernels. Without them, ops that accumulate into shared rows in parallel (the backward of
    the planners' gathers, ``index_add_``) sum in a varying order across threads, so two runs
    of one recipe drift apart. A CUDA device keeps torch's defaults (its deterministic kernels
    need ``CUBLAS_WORKSPACE_CONFIG`` and cost speed). Process-wide, as torch's switch is."""
    if device.type == "cpu":
        torch.use_deterministic_algorithms(True, warn_only=True)
