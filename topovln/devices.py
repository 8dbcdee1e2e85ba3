"""Torch devices from config strings: "auto" (CUDA when available, else the CPU), "cpu", "cuda",
"cuda:1", ...; every training and evaluation loop reads its ``device`` field through these.
Beside them, what a run's float results depend on besides its recipe: the deterministic-kernel
switch, the host's facts (``host_info``, in every run's summary) and a digest of trained weights.

Example:
    >>> resolve_device("cpu")
    device(type='cpu')
    >>> resolve_device("auto").type in ("cpu", "cuda")
    True
"""

from __future__ import annotations

import hashlib
import platform
from collections.abc import Mapping
from typing import Any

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
    """Bit-for-bit repeatable training on the CPU for a given thread count: torch's
    deterministic kernels. Without them, ops that accumulate into shared rows in parallel (the
    backward of the planners' gathers, ``index_add_``) sum in a varying order across threads, so
    two runs of one recipe drift apart. Another thread count still sums in another order, and
    another kind of CPU may run other kernels, so a recipe repeats its numbers bit for bit at its
    own ``threads`` on the same kind of CPU (``host_info`` records both). A CUDA device keeps
    torch's defaults (its deterministic kernels need ``CUBLAS_WORKSPACE_CONFIG`` and cost
    speed). Process-wide, as torch's switch is."""
    if device.type == "cpu":
        torch.use_deterministic_algorithms(True, warn_only=True)


def host_info() -> dict[str, Any]:
    """What besides the recipe decides a run's float results: torch's version and thread count,
    the CPU and the kernel set torch picked for it (``cpu_capability``: "AVX2", "AVX512", ...),
    and the CUDA device when there is one. Two trainings of one recipe at other thread counts
    sum in other orders and part within an epoch; across kinds of CPU they may too."""
    info: dict[str, Any] = {
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "cpu": _cpu_name(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
    }
    if torch.cuda.is_available():
        info["cuda"] = torch.cuda.get_device_name()
    return info


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def weights_digest(state_dict: Mapping[str, torch.Tensor]) -> str:
    """First 16 hex digits of the SHA-256 of a state dict's names, dtypes, shapes and values:
    two trainings that ended bit for bit alike share it, whatever else their files hold.

    Example:
        >>> weights_digest({"w": torch.zeros(2)}) == weights_digest({"w": torch.zeros(2)})
        True
    """
    h = hashlib.sha256()
    for name in sorted(state_dict):
        t = state_dict[name].detach().cpu()
        h.update(f"{name}:{t.dtype}:{tuple(t.shape)};".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    return h.hexdigest()[:16]
