"""The simulator of one house: panoramas (rendered with SAPIEN, cached) and discrete motion.

Build it inside the process that uses it (an environment worker): the SAPIEN scene is not
picklable, so environments pass the house and the config and construct the simulator lazily.

Example:
    >>> import numpy as np
    >>> from topovln.sim import Action, AgentState, Simulator
    >>> from topovln.world import generate_house
    >>> sim = Simulator(generate_house(seed=0))
    >>> state = AgentState(*sim.navgrid.sample_navigable(np.random.default_rng(0), 1)[0], 0.0)
    >>> state, collided = sim.step(state, Action.FORWARD)
    >>> sim.render((state.x, state.y)).rgb.shape
    (64, 192, 3)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from topovln.sim.cache import RenderCache
from topovln.sim.kinematics import AgentState, SegmentChecker, step_agent, turn_steps
from topovln.sim.rig import Panorama, PanoramaConfig, PanoramaRig
from topovln.sim.scene import build_scene
from topovln.world.geometry import FORWARD_M
from topovln.world.house import House
from topovln.world.mesh_scene import MeshScene


@dataclass(frozen=True)
class SimConfig:
    """Simulator settings.

    pano: panorama size and camera rig.
    cache_size: most panoramas kept in the LRU render cache (0 keeps none). One cpu-preset
        panorama is about 86 kB (rgb + depth), so the default can hold about 350 MB.
    cache_quantum: positions are snapped to a grid of this many metres before rendering, and
        the snapped position is the cache key (0 renders at the exact position, uncached).
    forward_m: length of a FORWARD step, metres.
    turn_deg: angle of a TURN_LEFT / TURN_RIGHT, a positive multiple of 15 degrees.
    sliding: a blocked FORWARD slides along the obstacle instead of stopping.
    """

    pano: PanoramaConfig = field(default_factory=PanoramaConfig)
    cache_size: int = 4096
    cache_quantum: float = 0.05
    forward_m: float = FORWARD_M
    turn_deg: float = 15.0
    sliding: bool = False

    def __post_init__(self) -> None:
        def bad(name: str, allowed: str) -> ValueError:
            return ValueError(f"SimConfig.{name}={getattr(self, name)!r}: expected {allowed}")

        if not isinstance(self.pano, PanoramaConfig):
            raise bad("pano", "a PanoramaConfig")
        if not (isinstance(self.cache_size, int) and self.cache_size >= 0):
            raise bad("cache_size", "an int >= 0")
        if not (math.isfinite(self.cache_quantum) and 0 <= self.cache_quantum <= 0.5):
            raise bad("cache_quantum", "metres in [0, 0.5]")
        if not (math.isfinite(self.forward_m) and self.forward_m > 0):
            raise bad("forward_m", "> 0 metres")
        try:
            turn_steps(self.turn_deg)
        except ValueError:
            raise bad("turn_deg", "a positive multiple of 15 degrees") from None


class Simulator:
    """Renders panoramas of ``house`` (a house or a mesh scene) and moves an agent on ``navgrid``.

    ``navgrid`` defaults to ``NavGrid.from_scene(house)``. ``renders`` counts panoramas actually
    rendered (cache misses included, hits not); ``cache`` exposes hit and miss counters.
    """

    def __init__(
        self,
        house: House | MeshScene,
        config: SimConfig | None = None,
        navgrid: SegmentChecker | None = None,
    ) -> None:
        self.house = house
        self.config = config = config or SimConfig()
        if navgrid is None:
            from topovln.world.navgrid import NavGrid

            navgrid = NavGrid.from_scene(house)
        self.navgrid = navgrid
        self.rig = PanoramaRig(build_scene(house), config.pano)
        self.cache: RenderCache[Panorama] | None = (
            RenderCache(config.cache_size, config.cache_quantum)
            if config.cache_quantum > 0
            else None
        )
        self.renders = 0

    def render(self, xy: Sequence[float] | np.ndarray) -> Panorama:
        """Panorama at world ``xy`` (fixed global orientation, so no heading is needed).

        With a cache quantum the panorama is rendered at ``xy`` snapped to that grid, so the result
        depends only on the grid point, never on what was rendered before. The arrays returned
        are read-only (they may be shared with the cache).
        """
        if self.cache is None:
            return self._render(xy)
        key = self.cache.key(xy)
        pano = self.cache.get(key)
        if pano is None:
            pano = self._render(self.cache.snap(key))
            self.cache.put(key, pano)
        return pano

    def _render(self, xy: Sequence[float]) -> Panorama:
        pano = self.rig.render(xy)
        self.renders += 1
        for a in (pano.rgb, pano.depth, pano.semantic):
            if a is not None:
                a.flags.writeable = False
        return pano

    def step(self, state: AgentState, action: int) -> tuple[AgentState, bool]:
        """Apply ``action`` with this simulator's step length, turn angle and sliding rule;
        returns the new state and whether a forward move collided."""
        cfg = self.config
        return step_agent(state, action, self.navgrid, cfg.forward_m, cfg.turn_deg, cfg.sliding)
