"""Scenes (procedural houses, mesh files) and their navigation grid (numpy; no simulator).

Example:
    >>> import numpy as np
    >>> from topovln.world import NavGrid, generate_house
    >>> house = generate_house(seed=0)
    >>> grid = NavGrid.from_house(house)
    >>> grid.is_navigable(grid.sample_navigable(np.random.default_rng(0), 1)[0])
    True
"""

from topovln.world.generator import HouseConfig, generate_house
from topovln.world.house import (
    FURNITURE_CATEGORIES,
    ROOM_TYPES,
    Door,
    Furniture,
    House,
    Material,
    Room,
    WallSegment,
    category_id,
    scene_id,
)
from topovln.world.house_io import load_house, save_house
from topovln.world.mesh_scene import (
    MeshScene,
    MeshSceneConfig,
    is_mesh_scene,
    load_mesh_scene,
    load_scene_file,
)
from topovln.world.navgrid import NavGrid

__all__ = [
    "FURNITURE_CATEGORIES",
    "ROOM_TYPES",
    "Door",
    "Furniture",
    "House",
    "HouseConfig",
    "Material",
    "MeshScene",
    "MeshSceneConfig",
    "NavGrid",
    "Room",
    "WallSegment",
    "category_id",
    "generate_house",
    "is_mesh_scene",
    "load_mesh_scene",
    "load_scene_file",
    "load_house",
    "save_house",
    "scene_id",
]
