"""Strict parsing of house documents, and loading and saving house files.

Every field is checked against the dataclasses in :mod:`topovln.world.house`: a missing field
(one without a default), an unknown field or a value of the wrong type raises ``ValueError``
naming the source, the field path (``rooms[3].x0``), the value and what was expected.

Example:
    >>> from topovln.world import generate_house
    >>> import tempfile, pathlib
    >>> house = generate_house(seed=1)
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "house.json"
    >>> save_house(house, path)
    >>> load_house(path) == house
    True
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import types
import typing
from pathlib import Path
from typing import Any

from topovln.world.house import FURNITURE_CATEGORIES, ROOM_TYPES, House


class _Bad(Exception):
    def __init__(self, path: str, value: Any, expected: str) -> None:
        self.path, self.value, self.expected = path, value, expected


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _parse(value: Any, hint: Any, path: str) -> Any:
    """Convert the JSON value at ``path`` to the type ``hint``."""
    origin = typing.get_origin(hint)
    if hint is Any:
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise _Bad(path, value, "true or false")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _Bad(path, value, "an integer")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Bad(path, value, "a number")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise _Bad(path, value, "a string")
        return value
    if origin in (types.UnionType, typing.Union):
        for option in typing.get_args(hint):
            try:
                return _parse(value, option, path)
            except _Bad:
                continue
        raise _Bad(path, value, f"one of {typing.get_args(hint)}")
    if hint is type(None):
        if value is not None:
            raise _Bad(path, value, "null")
        return None
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list):
            raise _Bad(path, value, "a list")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_parse(v, args[0], f"{path}[{k}]") for k, v in enumerate(value))
        if len(value) != len(args):
            raise _Bad(path, value, f"a list of {len(args)} items")
        return tuple(
            _parse(v, a, f"{path}[{k}]") for k, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if origin is dict:
        key_t, val_t = typing.get_args(hint)
        if not isinstance(value, dict):
            raise _Bad(path, value, "an object")
        return {_parse(k, key_t, path): _parse(v, val_t, f"{path}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(hint):
        return _parse_dataclass(value, hint, path)
    raise TypeError(f"house_io cannot parse type {hint!r} at {path}")


def _parse_dataclass(value: Any, cls: type, path: str) -> Any:
    if not isinstance(value, dict):
        raise _Bad(path or cls.__name__, value, f"an object ({cls.__name__})")
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}
    prefix = f"{path}." if path else ""
    for key in value:
        if key not in known:
            raise _Bad(f"{prefix}{key}", value[key], f"no such field in {cls.__name__}")
    kwargs = {}
    for name, f in known.items():
        if name not in value:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise _Bad(f"{prefix}{name}", "<missing>", f"a field of {cls.__name__}")
            continue
        kwargs[name] = _parse(value[name], hints[name], f"{prefix}{name}")
    return cls(**kwargs)


def _check_meaning(house: House) -> None:
    """Checks beyond types: ids match positions, names are known, rectangles are proper."""
    for k, r in enumerate(house.rooms):
        if r.id != k:
            raise _Bad(f"rooms[{k}].id", r.id, f"{k} (ids are positions in the list)")
        if r.type not in ROOM_TYPES:
            raise _Bad(f"rooms[{k}].type", r.type, f"one of {ROOM_TYPES}")
        if not (r.x0 < r.x1 and r.y0 < r.y1):
            raise _Bad(f"rooms[{k}]", (r.x0, r.y0, r.x1, r.y1), "x0 < x1 and y0 < y1")
    n = len(house.rooms)
    if n == 0:
        raise _Bad("rooms", [], "at least one room")
    for k, d in enumerate(house.doors):
        if d.axis not in ("x", "y"):
            raise _Bad(f"doors[{k}].axis", d.axis, '"x" or "y"')
        if not all(0 <= r < n for r in d.rooms):
            raise _Bad(f"doors[{k}].rooms", list(d.rooms), f"room ids in [0, {n})")
    for k, f in enumerate(house.furniture):
        if f.id != k:
            raise _Bad(f"furniture[{k}].id", f.id, f"{k} (ids are positions in the list)")
        if f.category not in FURNITURE_CATEGORIES:
            raise _Bad(f"furniture[{k}].category", f.category, "a name in FURNITURE_CATEGORIES")
        if not 0 <= f.room < n:
            raise _Bad(f"furniture[{k}].room", f.room, f"a room id in [0, {n})")


def house_from_dict(data: Any, source: str = "<dict>") -> House:
    """Build a :class:`House` from parsed JSON, checking every field; errors name ``source``."""
    try:
        house = _parse_dataclass(data, House, "")
        _check_meaning(house)
    except _Bad as e:
        raise ValueError(
            f"{source}: field {e.path} = {_show(e.value)}: expected {e.expected}"
        ) from None
    return house


def load_house(path: str | os.PathLike) -> House:
    """Read a house JSON file written by :func:`save_house`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ValueError(f"{path}: cannot read house file ({e.strerror})") from None
    return House.from_json(text, source=str(path))


def save_house(house: House, path: str | os.PathLike) -> None:
    """Write ``house`` as JSON, atomically: readers see the old file or the new one, never half."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(house.to_json())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
