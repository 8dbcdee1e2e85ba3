"""Build a SAPIEN scene (visual bodies only) from a :class:`~topovln.world.house.House` or a
:class:`~topovln.world.mesh_scene.MeshScene`.

Collisions are answered by the navigation grid, so the scene holds render bodies and lights only.
There is one render entity per semantic class (floor, wall, ceiling, door frame, each furniture
category present), each a single merged triangle mesh (see :mod:`topovln.sim.mesh` for why) whose
vertices pick their colour and roughness from a shared palette texture. A lookup table indexed by
the entity's ``per_scene_id`` (what the camera's segmentation channel reports) gives the semantic
id of every pixel. A house becomes :class:`~topovln.world.mesh_scene.MeshPart` surfaces first
(``house_parts``), so a house and a mesh file reach SAPIEN through the same code
(``scene_from_parts``) and a house exports to .glb from the very meshes SAPIEN renders.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sapien

from topovln.sim.furniture import RGB, Part, furniture_parts, shade
from topovln.sim.mesh import Mesh, part_mesh
from topovln.world.house import (
    SEMANTIC_CEILING,
    SEMANTIC_DOOR,
    SEMANTIC_FLOOR,
    SEMANTIC_WALL,
    House,
    category_id,
)
from topovln.world.mesh_scene import MeshPart, MeshScene

CEILING_RGB: RGB = (0.95, 0.95, 0.93)
DOOR_FRAME_RGB: RGB = (0.45, 0.3, 0.2)
DOOR_HEIGHT = 2.05  # top of a door opening; the wall above it is closed by a lintel
FRAME_WIDTH = 0.06  # door frame trim, each side of the opening
SLAB = 0.02  # thickness of floor and ceiling slabs
MAX_PALETTE = 4096  # texels in the one-row surface texture (a limit every Vulkan device meets)

# Ambient light plus directional lights (the minimal shader takes at most three, and they cost
# nothing per pixel without shadow maps): a key light from above, a weaker fill from the other
# side, so walls facing different ways get different brightness (an orientation cue), and a
# bounce light from below that brightens the ceiling as light reflected off the floor would.
AMBIENT = (0.3, 0.3, 0.3)
LIGHTS = (
    ((0.4, 0.7, -1.0), (0.85, 0.83, 0.78)),
    ((-0.8, -0.3, -0.6), (0.35, 0.36, 0.4)),
    ((0.1, 0.2, 1.0), (0.35, 0.35, 0.35)),
)


@dataclass
class HouseScene:
    """A built scene and the semantic id of each entity (``semantic_lut[per_scene_id]``,
    int16, 0 for entities without one)."""

    scene: sapien.Scene
    semantic_lut: np.ndarray


def _box(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, rgb: RGB) -> Part:
    c = ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2)
    return Part("box", c, ((x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2), rgb)


def _door_frame_parts(house: House) -> list[Part]:
    """Trim around every door opening and a lintel closing the opening above it.

    Door gaps in the generated walls run up to the ceiling. The trim reaches 1 cm into the gap and
    stands 1 cm proud of the wall faces, and the lintel starts 1 cm inside the trim's top bar, so
    no two faces are coplanar (coplanar faces of different colours flicker between renders)."""
    t = house.wall_thickness / 2 + 0.01
    top = min(DOOR_HEIGHT, house.ceiling_height - 2 * FRAME_WIDTH)
    trim, e = DOOR_FRAME_RGB, 0.01
    parts = []
    for d in house.doors:
        half = d.width / 2
        # (u0, u1, v0, v1, z0, z1, colour): u along the wall, v across it.
        pieces = (
            (-half - FRAME_WIDTH, -half + e, -t, t, 0.0, top, trim),
            (half - e, half + FRAME_WIDTH, -t, t, 0.0, top, trim),
            (-half - FRAME_WIDTH, half + FRAME_WIDTH, -t, t, top - e, top + FRAME_WIDTH, trim),
            (-half, half, -t + e, t - e, top, house.ceiling_height, shade(trim, 1.6)),  # lintel
        )
        parts.extend(_wall_aligned_box(d.x, d.y, d.axis, *piece) for piece in pieces)
    return parts


def _wall_aligned_box(
    x: float,
    y: float,
    axis: str,
    u0: float,
    u1: float,
    v0: float,
    v1: float,
    z0: float,
    z1: float,
    rgb: RGB,
) -> Part:
    if axis == "x":
        ext = (x + u0, x + u1, y + v0, y + v1)
    elif axis == "y":
        ext = (x + v0, x + v1, y + u0, y + u1)
    else:
        raise ValueError(f"door axis {axis!r} is not 'x' or 'y'")
    return _box(*ext, z0, z1, rgb)


def _structure(house: House) -> list[tuple[int, Part, float]]:
    """(semantic id, part in world coordinates, roughness) of floors, walls, ceiling, doors."""
    out = []
    for r in house.rooms:
        floor = _box(r.x0, r.x1, r.y0, r.y1, -SLAB, 0.0, r.floor.rgb)
        out.append((SEMANTIC_FLOOR, floor, r.floor.roughness))
    for w in house.walls:
        hx, hy = w.sx / 2, w.sy / 2
        part = _box(w.x - hx, w.x + hx, w.y - hy, w.y + hy, 0.0, w.height, w.material.rgb)
        out.append((SEMANTIC_WALL, part, w.material.roughness))
    x0, y0, x1, y1 = house.bounds
    m, top = house.wall_thickness, house.ceiling_height
    ceiling = _box(x0 - m, x1 + m, y0 - m, y1 + m, top, top + SLAB, CEILING_RGB)
    out.append((SEMANTIC_CEILING, ceiling, 0.9))
    out.extend((SEMANTIC_DOOR, p, 0.6) for p in _door_frame_parts(house))
    return out


class _Palette:
    """Distinct (colour, roughness) pairs as texels of a one-row texture, so a whole entity can be
    one mesh whose vertices pick their surface by texture coordinate."""

    def __init__(self) -> None:
        self._index: dict[tuple[RGB, float], int] = {}

    def uv(self, rgb: RGB, roughness: float, n_vertices: int) -> np.ndarray:
        """Texture coordinates in texel units along u; the caller divides by ``len(self)``."""
        key = (tuple(float(c) for c in rgb), float(roughness))
        i = self._index.setdefault(key, len(self._index))
        return np.tile(np.array([[i + 0.5, 0.5]], dtype=np.float32), (n_vertices, 1))

    def textures(self) -> tuple[np.ndarray, np.ndarray]:
        """(colour, roughness) float32 [1, N, 4] textures; call after the last ``uv``."""
        if len(self._index) > MAX_PALETTE:
            raise ValueError(f"the house has {len(self._index)} surfaces, at most {MAX_PALETTE}")
        texels = np.ones((1, len(self._index), 4), dtype=np.float32)
        rough = np.ones_like(texels)
        for (rgb, r), i in self._index.items():
            texels[0, i, :3] = rgb
            rough[0, i, :] = r
        return texels, rough

    def __len__(self) -> int:
        return len(self._index)


def _texture(texels: np.ndarray, filtering: str) -> sapien.render.RenderTexture2D:
    fmt = "R8G8B8A8Unorm" if texels.dtype == np.uint8 else "R32G32B32A32Sfloat"
    data = texels if texels.dtype == np.uint8 else texels.astype(np.float32)
    return sapien.render.RenderTexture2D(np.ascontiguousarray(data), fmt, 1, filtering, "repeat")


def house_parts(house: House) -> list[MeshPart]:
    """The surfaces of ``house`` (floors, walls, ceiling, door frames, furniture): one merged
    mesh per semantic class, all sharing one palette texture of exact (float32) colours. The
    SAPIEN scene and the exported .glb (:mod:`topovln.sim.export`) are both built from these.

    Example:
        >>> parts = house_parts(generate_house(seed=0))
        >>> parts[0].name
        'semantic_1'
    """
    palette = _Palette()
    meshes: dict[int, list[Mesh]] = defaultdict(list)  # semantic id -> world-frame meshes
    uvs: dict[int, list[np.ndarray]] = defaultdict(list)

    def add(sem: int, mesh: Mesh, rgb: RGB, roughness: float) -> None:
        meshes[sem].append(mesh)
        uvs[sem].append(palette.uv(rgb, roughness, len(mesh.vertices)))

    for sem, part, rough in _structure(house):
        add(sem, part_mesh(part), part.rgb, rough)
    for f in house.furniture:
        for part in furniture_parts(f.category, f.size[0], f.size[1], f.height, f.material.rgb):
            mesh = part_mesh(part).transformed(f.yaw, (f.x, f.y, 0.0))
            add(category_id(f.category), mesh, part.rgb, f.material.roughness)

    colour, roughness = palette.textures()
    out = []
    for sem in sorted(meshes):
        mesh = Mesh.concat(meshes[sem])
        uv = np.concatenate(uvs[sem]) / np.array([len(palette), 1.0], dtype=np.float32)
        out.append(
            MeshPart(
                f"semantic_{sem}",
                mesh.vertices,
                mesh.triangles,
                mesh.normals,
                uv.astype(np.float32),
                colour,
                roughness,
                base_color=(1.0, 1.0, 1.0, 1.0),
                semantic=sem,
                # The house's grid keeps its doorways open: the trim is decoration there.
                obstacle=sem != SEMANTIC_DOOR,
            )
        )
    return out


def _material(part: MeshPart, cache: dict[int, sapien.render.RenderTexture2D]):
    """The SAPIEN material of ``part``; textures shared between parts are uploaded once.
    Nearest filtering keeps a palette texel's value exact (float palettes); image textures
    (uint8, e.g. loaded from a file) are filtered linearly."""

    def texture(arr: np.ndarray) -> sapien.render.RenderTexture2D:
        if id(arr) not in cache:
            cache[id(arr)] = _texture(arr, "linear" if arr.dtype == np.uint8 else "nearest")
        return cache[id(arr)]

    mat = sapien.render.RenderMaterial(
        base_color=list(part.base_color),
        metallic=part.metallic,
        roughness=part.roughness,
        specular=0.2,
    )
    if part.uv is not None and part.texture is not None:
        mat.base_color_texture = texture(part.texture)
    if part.uv is not None and part.roughness_texture is not None:
        mat.roughness_texture = texture(part.roughness_texture)
    return mat


def scene_from_parts(parts: Sequence[MeshPart]) -> HouseScene:
    """A SAPIEN scene of ``parts`` (one render entity each) with the lights every scene uses."""
    scene = sapien.Scene()
    lut = {}
    textures: dict[int, sapien.render.RenderTexture2D] = {}
    for part in parts:
        uv = part.uv if part.uv is not None else np.zeros((len(part.vertices), 2), np.float32)
        body = sapien.render.RenderBodyComponent()
        body.attach(
            sapien.render.RenderShapeTriangleMesh(
                np.ascontiguousarray(part.vertices, dtype=np.float32),
                np.ascontiguousarray(part.triangles, dtype=np.uint32),
                np.ascontiguousarray(part.normals, dtype=np.float32),
                np.ascontiguousarray(uv, dtype=np.float32),
                _material(part, textures),
            )
        )
        entity = sapien.Entity()
        entity.name = part.name
        entity.add_component(body)
        scene.add_entity(entity)
        lut[entity.per_scene_id] = part.semantic

    scene.set_ambient_light(list(AMBIENT))
    for direction, colour in LIGHTS:
        scene.add_directional_light(list(direction), list(colour), shadow=False)
    table = np.zeros(max(lut) + 1, dtype=np.int16)
    for sid, sem in lut.items():
        table[sid] = sem
    return HouseScene(scene, table)


def build_scene(scene: House | MeshScene) -> HouseScene:
    """A SAPIEN scene of a house (room floors, walls, ceiling, door frames, furniture) or of a
    mesh scene (its parts with their own materials), with the lights.

    Example:
        >>> built = build_scene(generate_house(seed=0))
        >>> int(built.semantic_lut.max()) >= 10  # some furniture
        True
    """
    return scene_from_parts(scene.parts if isinstance(scene, MeshScene) else house_parts(scene))
