"""The clearance C_low on SAPIEN's depth: what it calls blocked is what the navigation grid
blocks, in a house whose every obstacle reaches the camera's height (walls only)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch

from topovln.modules.controller import ClearanceController
from topovln.sim import SimConfig, Simulator
from topovln.sim.rig import PanoramaConfig
from topovln.world import generate_house
from topovln.world.geometry import N_SECTORS, SECTOR_RAD


def test_every_wall_in_the_way_of_a_step_is_seen():
    house = dataclasses.replace(generate_house(seed=10000), furniture=())
    sim = Simulator(house, SimConfig(pano=PanoramaConfig(height=32, width=96)))
    points = sim.navgrid.sample_navigable(np.random.default_rng(0), 40)
    depth = torch.stack([torch.from_numpy(sim.render(p).depth.copy()) for p in points])
    seen = ClearanceController().blocked(depth).numpy()
    steps = 0.25 * np.stack(
        [np.cos(np.arange(N_SECTORS) * SECTOR_RAD), np.sin(np.arange(N_SECTORS) * SECTOR_RAD)], -1
    )
    grid = np.array([[not sim.navgrid.segment_free(p, p + d) for d in steps] for p in points])
    assert grid.sum() > 40  # positions near walls are among them
    assert seen[grid].all()  # no step the grid blocks is called free
    assert (seen & ~grid).sum() / (~grid).sum() < 0.15  # and few free ones blocked (margins)
    assert math.isclose(ClearanceController().reach, 0.48)
