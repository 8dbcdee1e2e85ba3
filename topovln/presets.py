"""Named presets of frozen config dataclasses, with field overrides.

Imports nothing from topovln, so every layer may use it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any, TypeVar

T = TypeVar("T")


def preset_with_overrides(
    cls: type[T], presets: Mapping[str, T], name: str, overrides: Mapping[str, Any]
) -> T:
    """``presets[name]`` with the fields in ``overrides`` replaced (validated again by the
    dataclass); a ValueError naming ``cls`` for an unknown preset name or field.

    Example:
        >>> from dataclasses import dataclass
        >>> @dataclass(frozen=True)
        ... class Size:
        ...     width: int = 1
        >>> preset_with_overrides(Size, {"small": Size()}, "small", {"width": 3})
        Size(width=3)
    """
    if name not in presets:
        raise ValueError(f"{cls.__name__}.preset: unknown name {name!r}; expected {list(presets)}")
    unknown = sorted(set(overrides) - {f.name for f in fields(cls)})
    if unknown:
        raise ValueError(f"{cls.__name__}.preset({name!r}): unknown fields {unknown}")
    return replace(presets[name], **overrides)
