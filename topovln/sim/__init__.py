"""Simulator layer: SAPIEN scenes of houses, panorama rendering, render cache, agent motion.

Only this package imports SAPIEN.

Example:
    >>> from topovln.sim import Simulator, SimConfig, PanoramaConfig
    >>> from topovln.world import generate_house
    >>> sim = Simulator(generate_house(seed=0), SimConfig(pano=PanoramaConfig.preset("cpu")))
    >>> sim.render((2.0, 2.0)).depth.shape
    (64, 192, 1)
"""

from topovln.sim.cache import RenderCache
from topovln.sim.kinematics import Action, AgentState, SegmentChecker, step_agent
from topovln.sim.rig import CameraLayout, Panorama, PanoramaConfig, PanoramaRig, camera_layout
from topovln.sim.scene import HouseScene, build_scene
from topovln.sim.simulator import SimConfig, Simulator

__all__ = [
    "Action",
    "AgentState",
    "CameraLayout",
    "HouseScene",
    "Panorama",
    "PanoramaConfig",
    "PanoramaRig",
    "RenderCache",
    "SegmentChecker",
    "SimConfig",
    "Simulator",
    "build_scene",
    "camera_layout",
    "step_agent",
]
