"""Free labels for node encoder pretraining: a panorama's room type and the object categories
it shows, read from the house and from a semantic render (topovln.sim, PanoramaConfig.semantic).

Objects are the furniture categories plus door frames; a category is visible when its pixels
cover at least ``min_fraction`` of the panorama.

Example:
    >>> views = render_views(house, xy, PanoramaConfig.preset("cpu"), 0.002)  # doctest: +SKIP
    >>> views.room.shape, views.objects.shape  # doctest: +SKIP
    ((40,), (40, 25))
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import torch

from topovln.world.house import (
    FURNITURE_CATEGORIES,
    ROOM_TYPES,
    SEMANTIC_DOOR,
    House,
    category_id,
)

OBJECT_NAMES = (*FURNITURE_CATEGORIES, "door")
OBJECT_IDS = np.array([category_id(c) for c in FURNITURE_CATEGORIES] + [SEMANTIC_DOOR])
NO_ROOM = -1  # label of a view outside every room (ignored by the room loss)


@dataclass
class Views:
    """Labelled panoramas: rgb uint8 [N, H, W, 3], depth float32 metres [N, H, W, 1], room
    int64 [N] (index into ROOM_TYPES, NO_ROOM outside), objects bool [N, len(OBJECT_NAMES)]."""

    rgb: np.ndarray
    depth: np.ndarray
    room: np.ndarray
    objects: np.ndarray

    def __len__(self) -> int:
        return len(self.room)

    @classmethod
    def concat(cls, parts: Sequence[Views]) -> Views:
        if not parts:
            raise ValueError("Views.concat: no views to join")
        return cls(
            *(
                np.concatenate([getattr(p, k) for p in parts])
                for k in ("rgb", "depth", "room", "objects")
            )
        )

    def inputs(self, rows: np.ndarray, depth_scale: float) -> torch.Tensor:
        """Encoder inputs float32 [len(rows), H, W, 4] (RGB / 255, depth / depth_scale)."""
        return panorama_tensor(self.rgb[rows], self.depth[rows], depth_scale)


def panorama_tensor(rgb: np.ndarray, depth: np.ndarray, depth_scale: float) -> torch.Tensor:
    """uint8 RGB [..., H, W, 3] and depth metres [..., H, W, 1] -> float32 [..., H, W, 4]."""
    if rgb.shape[:-1] != depth.shape[:-1] or rgb.shape[-1] != 3 or depth.shape[-1] != 1:
        raise ValueError(
            f"panorama_tensor: rgb {rgb.shape} and depth {depth.shape} are not "
            "[..., H, W, 3] and [..., H, W, 1]"
        )
    return torch.cat(
        [
            torch.from_numpy(np.ascontiguousarray(rgb)).float() / 255.0,
            torch.from_numpy(np.ascontiguousarray(depth)).float() / depth_scale,
        ],
        -1,
    )


def room_labels(house: House, positions: np.ndarray) -> np.ndarray:
    """Room type index of each world point (N, 2); NO_ROOM where no room holds it."""
    out = np.full(len(positions), NO_ROOM, dtype=np.int64)
    for i, (x, y) in enumerate(np.asarray(positions, dtype=np.float64)):
        room = house.room_at(float(x), float(y))
        if room is not None:
            out[i] = ROOM_TYPES.index(room.type)
    return out


def visible_objects(semantic: np.ndarray, min_fraction: float) -> np.ndarray:
    """bool [N, len(OBJECT_NAMES)]: which categories cover >= min_fraction of each semantic
    panorama [N, H, W]."""
    flat = np.asarray(semantic, dtype=np.int64).reshape(len(semantic), -1)
    if flat.size and flat.min() < 0:
        raise ValueError(f"visible_objects: semantic ids must be >= 0, got {flat.min()}")
    size = max(int(OBJECT_IDS.max()), int(flat.max(initial=0))) + 1
    counts = np.stack([np.bincount(row, minlength=size) for row in flat]).reshape(-1, size)
    return counts[:, OBJECT_IDS] >= min_fraction * flat.shape[1]


def render_views(house: House, positions: np.ndarray, pano, min_fraction: float) -> Views:
    """Render RGB-D + semantics at world points (N, 2) with panorama config ``pano`` (its
    ``semantic`` flag is switched on) and label them."""
    from topovln.sim import SimConfig, Simulator  # SAPIEN only when rendering

    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    sim = Simulator(house, SimConfig(pano=replace(pano, semantic=True), cache_quantum=0.0))
    panos = [sim.render(p) for p in positions]
    return Views(
        rgb=np.stack([p.rgb for p in panos]),
        depth=np.stack([p.depth for p in panos]),
        room=room_labels(house, positions),
        objects=visible_objects(np.stack([p.semantic for p in panos]), min_fraction),
    )


def house_views(
    house: House,
    node_positions: np.ndarray,
    pano,
    min_fraction: float,
    extra_views: int,
    rng: np.random.Generator,
) -> Views:
    """Labelled views of one house: at its map nodes and at ``extra_views`` random navigable
    points drawn from ``rng``."""
    from topovln.world.navgrid import NavGrid

    extra = (
        NavGrid.from_house(house).sample_navigable(rng, extra_views)
        if extra_views
        else np.zeros((0, 2))
    )
    points = np.concatenate([np.asarray(node_positions, dtype=np.float64).reshape(-1, 2), extra])
    return render_views(house, points, pano, min_fraction)
