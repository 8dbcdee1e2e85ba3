"""A bounded LRU cache of renders keyed by position quantised to a grid.

Positions within ``quantum / 2`` of the same grid point share one entry. The simulator renders
at the grid point itself (``snap``), so what a position returns never depends on which nearby
position happened to be rendered first: cached and uncached runs give identical pixels.

Example:
    >>> cache = RenderCache(capacity=2, quantum=0.05)
    >>> key = cache.key((1.01, 2.0))
    >>> cache.get(key) is None, cache.misses
    (True, 1)
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from typing import Generic, TypeVar

V = TypeVar("V")
Key = tuple[int, int]


class RenderCache(Generic[V]):
    """LRU map from quantised (x, y) to a render.

    ``capacity``: most entries kept (0 stores nothing, every lookup misses).
    ``quantum``: grid step in metres (> 0); the simulator skips the cache when its quantum is 0.
    """

    def __init__(self, capacity: int, quantum: float) -> None:
        if capacity < 0:
            raise ValueError(f"RenderCache capacity={capacity!r} must be >= 0")
        if not (quantum > 0 and math.isfinite(quantum)):
            raise ValueError(f"RenderCache quantum={quantum!r} must be a positive number of metres")
        self.capacity = capacity
        self.quantum = quantum
        self.hits = 0
        self.misses = 0
        self._entries: OrderedDict[Key, V] = OrderedDict()

    def key(self, xy: Sequence[float]) -> Key:
        """Grid point nearest to ``xy``."""
        q = self.quantum
        return (math.floor(float(xy[0]) / q + 0.5), math.floor(float(xy[1]) / q + 0.5))

    def snap(self, key: Key) -> tuple[float, float]:
        """World position of a grid point."""
        return (key[0] * self.quantum, key[1] * self.quantum)

    def get(self, key: Key) -> V | None:
        """The entry for ``key`` (marked most recently used), or None; counts a hit or a miss."""
        value = self._entries.get(key)
        if value is None:
            self.misses += 1
            return None
        self.hits += 1
        self._entries.move_to_end(key)
        return value

    def put(self, key: Key, value: V) -> None:
        """Store ``value``, evicting the least recently used entries beyond ``capacity``."""
        if self.capacity == 0:
            return
        self._entries[key] = value
        self._entries.move_to_end(key)
        while len(self._entries) > self.capacity:
            self._entries.popitem(last=False)

    def clear(self) -> None:
        """Drop every entry and reset the counters."""
        self._entries.clear()
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, key: Key) -> bool:
        return key in self._entries
