"""Instructions for real shortest paths in generated houses: grounded, falsifiable, R2R-like in
length."""

import math

import numpy as np
import pytest

from topovln.language import check_instruction, generate_instructions
from topovln.world import NavGrid, generate_house


@pytest.fixture(scope="module")
def corpus():
    """About 70 shortest paths of 4-20 m between points in different rooms of 10 houses, three
    instructions each."""
    rng = np.random.default_rng(11)
    out = []
    for seed in range(10):
        house = generate_house(seed)
        grid = NavGrid.from_house(house)
        found = 0
        while found < 7:
            a, b = grid.sample_navigable(rng, 2)
            if house.room_at(*a).id == house.room_at(*b).id:
                continue
            path = grid.shortest_path(a, b)
            length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
            if not 4.0 <= length <= 20.0:
                continue
            heading = float(rng.uniform(-math.pi, math.pi)) if found % 2 else None
            out.append(
                (house, path, generate_instructions(house, path, rng, start_heading=heading))
            )
            found += 1
    return out


def test_grounded_on_generated_houses(corpus):
    bad = [
        (ins.text, f)
        for house, path, group in corpus
        for ins in group
        if (f := check_instruction(house, path, ins))
    ]
    assert bad == []


def test_false_versions_fail_on_generated_houses(corpus, tools):
    tried: dict[str, int] = {}
    for house, path, group in corpus:
        for ins in group:
            for name, bad in tools.mutants(house, ins):
                tried[name] = tried.get(name, 0) + 1
                assert check_instruction(house, path, bad), f"{name} passed: {bad.text}"
    for name in ("flip turn", "flip landmark", "distance", "final room"):
        assert tried.get(name, 0) >= 10, tried
    assert tried.get("flip door", 0) + tried.get("flip enter", 0) >= 5, tried


def test_length_statistics_near_r2r(corpus):
    words = np.array([ins.num_words for _, _, group in corpus for ins in group])
    assert len(words) >= 200
    p10, p50, p90 = np.percentile(words, [10, 50, 90])
    # R2R: mean about 29 words; most instructions between about 15 and 50.
    assert 24 <= words.mean() <= 34, words.mean()
    assert 12 <= p10 <= 22 and 22 <= p50 <= 34 and 38 <= p90 <= 55, (p10, p50, p90)
