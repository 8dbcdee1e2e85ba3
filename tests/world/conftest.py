"""Houses shared by the world tests (generated once per session: about 2 s)."""

import pytest

from topovln.world import NavGrid, generate_house

SEEDS = range(30)


@pytest.fixture(scope="session")
def houses():
    return [generate_house(s) for s in SEEDS]


@pytest.fixture(scope="session")
def grids(houses):
    return [NavGrid.from_house(h) for h in houses]
