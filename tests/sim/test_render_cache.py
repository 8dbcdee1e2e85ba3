"""LRU render cache keyed by quantised position."""

from __future__ import annotations

import pytest

from topovln.sim.cache import RenderCache


def test_keys_snap_to_the_grid():
    c = RenderCache(4, 0.05)
    assert c.key((1.01, -0.02)) == (20, 0) == c.key((0.976, 0.024))
    assert c.key((1.03, 0.0)) == (21, 0)
    assert c.snap((20, -3)) == pytest.approx((1.0, -0.15))


def test_hits_misses_and_lru_eviction():
    c: RenderCache[str] = RenderCache(2, 0.1)
    assert c.get((0, 0)) is None and (c.hits, c.misses) == (0, 1)
    c.put((0, 0), "a")
    c.put((1, 0), "b")
    assert c.get((0, 0)) == "a"  # now (1, 0) is the least recently used
    c.put((2, 0), "c")
    assert (1, 0) not in c and (0, 0) in c and len(c) == 2
    assert (c.hits, c.misses) == (1, 1)
    c.clear()
    assert len(c) == 0 and (c.hits, c.misses) == (0, 0)


def test_zero_capacity_stores_nothing_and_bad_arguments_are_named():
    c = RenderCache(0, 0.05)
    c.put((0, 0), "a")
    assert len(c) == 0 and c.get((0, 0)) is None
    with pytest.raises(ValueError, match="capacity=-1"):
        RenderCache(-1, 0.05)
    with pytest.raises(ValueError, match="quantum=0"):
        RenderCache(1, 0)
