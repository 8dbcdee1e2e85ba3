"""Scenes from mesh files (.glb / .gltf / .obj / .ply): geometry, surfaces and navigable space.

A :class:`MeshScene` stands where a :class:`~topovln.world.house.House` does: it has an integer
``seed`` (the id of its maps), ``to_json`` (what its maps' cache key digests), ``bounds``,
``room_at`` (None everywhere: mesh scenes carry no room labels) and empty room / door / wall /
furniture lists, and ``navgrid(cell, agent_radius)`` gives its :class:`NavGrid` from the
geometry (:mod:`topovln.world.mesh_grid`). The simulator renders its ``parts`` with their own
materials (base-colour and roughness textures, vertex colours).

Loading (trimesh) puts the mesh in the world frame: scaled to metres, rotated so that z is up
(a y-up file, as Habitat's .glb scenes are, maps (x, y, z) to (x, -z, y), the same axes as
:mod:`topovln.data.vlnce`), and moved down so that the chosen floor is at height 0 (the camera
rig stands on it). One floor at a time: ``MeshSceneConfig.floor_height`` picks it by height.

Example:
    >>> scene = load_mesh_scene("house.glb")                        # doctest: +SKIP
    >>> scene.navgrid(0.05, 0.18).navigable_area > 0                # doctest: +SKIP
    True
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np

from topovln.world.mesh_grid import FLOOR_MATCH, MIN_FLOOR_AREA, find_floors, mesh_navgrid
from topovln.world.navgrid import NavGrid

MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".ply")
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
MAX_PALETTE_WIDTH = 4096  # texels per row of a vertex-colour palette texture
SEED_BASE = 1_000_000_000  # mesh scene ids sit above every generated house seed


def is_mesh_scene(scene_id: str) -> bool:
    """Whether ``scene_id`` names a mesh file (by its suffix) rather than a generated house."""
    return Path(scene_id).suffix.lower() in MESH_SUFFIXES


@dataclass(frozen=True)
class MeshSceneConfig:
    """How a mesh file becomes a scene.

    up_axis: the file's up axis, "y" (Habitat's .glb, glTF's convention) or "z".
    scale: metres per file unit (> 0).
    floor_height: height (metres, in the file's frame after scaling) of the floor to navigate;
        null takes the largest floor.
    step_height: surfaces up to this far above the floor are walked over (metres, >= 0).
    agent_height: surfaces between the step height and this height block the agent (metres,
        > step_height); what is higher (door lintels, ceilings) does not.
    """

    up_axis: Literal["y", "z"] = "y"
    scale: float = 1.0
    floor_height: float | None = None
    step_height: float = 0.15
    agent_height: float = 1.5

    def __post_init__(self) -> None:
        def bad(name: str, allowed: str) -> ValueError:
            return ValueError(f"MeshSceneConfig.{name}={getattr(self, name)!r}: expected {allowed}")

        if self.up_axis not in ("y", "z"):
            raise bad("up_axis", "'y' or 'z'")
        scale = self.scale
        if not (isinstance(scale, int | float) and math.isfinite(scale) and scale > 0):
            raise bad("scale", "a number > 0")
        if self.floor_height is not None and not math.isfinite(self.floor_height):
            raise bad("floor_height", "metres or null")
        if not 0 <= self.step_height:
            raise bad("step_height", ">= 0 metres")
        if not self.agent_height > self.step_height:
            raise bad("agent_height", f"> step_height ({self.step_height}) metres")


@dataclass(frozen=True, eq=False)
class MeshPart:
    """One surface of a scene, ready to render: ``vertices`` float32 [V, 3] (world frame),
    ``triangles`` uint32 [T, 3] (counter-clockwise seen from outside), ``normals`` float32
    [V, 3], ``uv`` float32 [V, 2] or None (texture coordinates, (0, 0) at the first texel of the
    first row), ``texture`` [H, W, 4] (uint8, or float32 in [0, 1]) base colour or None,
    ``roughness_texture`` like ``texture`` (roughness in channel 0) or None; the factors apply
    where there is no texture. ``semantic`` is a :mod:`topovln.world.house` semantic id (0:
    none). ``obstacle`` False: the part renders but does not block the agent (a glTF mesh whose
    ``extras`` hold ``"obstacle": false``, e.g. a house's door trim, which its own grid leaves
    out)."""

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray
    uv: np.ndarray | None = None
    texture: np.ndarray | None = None
    roughness_texture: np.ndarray | None = None
    base_color: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)
    roughness: float = 0.9
    metallic: float = 0.0
    semantic: int = 0
    obstacle: bool = True


@dataclass(frozen=True, eq=False)
class MeshScene:
    """A scene loaded from ``path``; ``scene_id`` names it in episode files and the map store."""

    scene_id: str
    path: str
    config: MeshSceneConfig
    digest: str  # sha256 of the file's bytes (first 16 hex digits)
    floor_z: float  # the chosen floor's height in the file's frame (metres, after scaling)
    floors: tuple[tuple[float, float], ...]  # (height, area m^2) of every floor found
    parts: tuple[MeshPart, ...] = field(repr=False)
    rooms: tuple = ()
    doors: tuple = ()
    walls: tuple = ()
    furniture: tuple = ()
    wall_thickness: float = 0.0
    meta: dict = field(default_factory=dict)
    _grids: dict = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        """How messages name the scene: its scene id."""
        return self.scene_id

    @property
    def seed(self) -> int:
        """The scene's integer id (its maps' id), from its scene id; above every house seed."""
        return SEED_BASE + int(hashlib.sha256(self.scene_id.encode()).hexdigest()[:7], 16)

    @cached_property
    def triangles(self) -> np.ndarray:
        """float64 [T, 3, 3]: every triangle of every part, world frame."""
        return np.concatenate(
            [p.vertices[p.triangles].astype(np.float64) for p in self.parts], axis=0
        )

    @cached_property
    def obstacle_triangles(self) -> np.ndarray:
        """float64 [T, 3, 3]: the triangles of the parts that block the agent."""
        return np.concatenate(
            [p.vertices[p.triangles].astype(np.float64) for p in self.parts if p.obstacle]
            or [np.zeros((0, 3, 3))],
            axis=0,
        )

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        lo, hi = self.triangles[..., :2].min((0, 1)), self.triangles[..., :2].max((0, 1))
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    @property
    def ceiling_height(self) -> float:
        return float(self.triangles[..., 2].max())

    @property
    def area(self) -> float:
        return float(dict(self.floors).get(self.floor_z, 0.0))

    def room_at(self, x: float, y: float) -> None:
        """Mesh scenes carry no room labels."""
        return None

    def to_json(self) -> str:
        """What the scene's maps depend on: the file's bytes and the loading settings."""
        doc = {"scene_id": self.scene_id, "digest": self.digest, "config": asdict(self.config)}
        return json.dumps(doc, sort_keys=True)

    def navgrid(self, cell: float = 0.05, agent_radius: float = 0.18) -> NavGrid:
        """Where the agent may stand on the chosen floor (height 0 in the world frame); built
        once per (cell, agent_radius)."""
        key = (float(cell), float(agent_radius))
        if key not in self._grids:
            cfg = self.config
            self._grids[key] = mesh_navgrid(
                self.obstacle_triangles, 0.0, cell, agent_radius, cfg.step_height, cfg.agent_height
            )
        return self._grids[key]


def _file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def _image(img) -> np.ndarray | None:
    """RGBA uint8 [H, W, 4] of a PIL image (None stays None)."""
    if img is None:
        return None
    return np.ascontiguousarray(np.asarray(img.convert("RGBA"), dtype=np.uint8))


def _palette_part(name: str, vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray):
    """A part whose faces take their colour from ``colours`` uint8 [T, 4]: the vertices are
    split per face and point at one texel of a palette texture each."""
    unique, index = np.unique(colours, axis=0, return_inverse=True)
    width = min(len(unique), MAX_PALETTE_WIDTH)
    rows = math.ceil(len(unique) / width)
    tex = np.zeros((rows * width, 4), np.uint8)
    tex[: len(unique)] = unique
    index = index.reshape(-1)
    texel = np.stack([index % width + 0.5, index // width + 0.5], 1) / [width, rows]
    verts = vertices[faces].reshape(-1, 3)
    normal = np.cross(verts[1::3] - verts[0::3], verts[2::3] - verts[0::3])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    return MeshPart(
        name,
        verts.astype(np.float32),
        np.arange(len(verts), dtype=np.uint32).reshape(-1, 3),
        np.repeat(normal, 3, axis=0).astype(np.float32),
        np.repeat(texel, 3, axis=0).astype(np.float32),
        tex.reshape(rows, width, 4),
    )


def _semantic(name: str) -> int:
    """The semantic id a part's name carries (``semantic_<id>``, as the house export names its
    nodes), else 0."""
    match = re.fullmatch(r"semantic_(\d+)", name)
    return int(match.group(1)) if match and int(match.group(1)) < 2**15 else 0


def _part(name: str, mesh, rotation: np.ndarray, offset: np.ndarray, path: Path) -> MeshPart:
    """A trimesh mesh as a :class:`MeshPart` in the world frame (its glTF ``extras`` may say
    ``"obstacle": false``)."""
    import dataclasses

    obstacle = mesh.metadata.get("obstacle", True)
    if not isinstance(obstacle, bool):
        raise ValueError(
            f"{path}: mesh {name!r} has extras obstacle={obstacle!r}; expected true or false"
        )
    part = _visual_part(name, mesh, rotation, offset)
    return dataclasses.replace(part, semantic=_semantic(name), obstacle=obstacle)


def _visual_part(name: str, mesh, rotation: np.ndarray, offset: np.ndarray) -> MeshPart:
    import trimesh

    vertices = np.asarray(mesh.vertices, dtype=np.float64) @ rotation.T + offset
    faces = np.asarray(mesh.faces, dtype=np.int64)
    visual = mesh.visual
    if visual.kind in ("vertex", "face"):
        return _palette_part(name, vertices, faces, np.asarray(visual.face_colors, np.uint8))
    normals = np.asarray(mesh.vertex_normals, dtype=np.float64) @ rotation.T  # rotation * scale
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    geometry = dict(
        vertices=vertices.astype(np.float32),
        triangles=faces.astype(np.uint32),
        normals=normals.astype(np.float32),
    )
    mat = getattr(visual, "material", None)
    if isinstance(mat, trimesh.visual.material.SimpleMaterial):
        mat = mat.to_pbr()
    if mat is None:
        return MeshPart(name, **geometry)
    factor = np.asarray(
        mat.baseColorFactor if mat.baseColorFactor is not None else [255] * 4, float
    )
    if factor.max() > 1.0:
        factor = factor / 255.0
    rough = mat.roughnessFactor if mat.roughnessFactor is not None else 0.9
    metal = mat.metallicFactor if mat.metallicFactor is not None else 0.0  # scans are not metal
    uv = getattr(visual, "uv", None)
    texture = roughness = None
    if uv is not None and len(uv) == len(vertices):
        texture = _image(mat.baseColorTexture)
        mr = _image(mat.metallicRoughnessTexture)
        if mr is not None:  # glTF keeps roughness in the green channel; the renderer reads red
            roughness = np.ascontiguousarray(mr[..., [1, 1, 1, 3]])
        # trimesh's v runs up from the image's last row; the renderer's from its first row.
        uv = np.stack([uv[:, 0], 1.0 - uv[:, 1]], 1).astype(np.float32)
    else:
        uv = None
    return MeshPart(
        name,
        **geometry,
        uv=uv if texture is not None or roughness is not None else None,
        texture=texture,
        roughness_texture=roughness,
        base_color=tuple(float(c) for c in factor),
        roughness=float(rough),
        metallic=float(metal),
    )


def load_mesh_scene(
    path: str | Path, config: MeshSceneConfig | None = None, scene_id: str | None = None
) -> MeshScene:
    """The scene of mesh file ``path`` (its id defaults to the file name).

    Raises ``FileNotFoundError`` / ``ValueError`` with one line naming the file: missing, an
    unsupported or unreadable format, no triangles, or no floor at the requested height.
    """
    import trimesh

    config = config or MeshSceneConfig()
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise ValueError(
            f"{path}: unsupported scene format {suffix or '(no suffix)'!r} "
            f"(expected one of {', '.join(MESH_SUFFIXES)})"
        )
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such mesh file")
    try:
        loaded = trimesh.load(str(path), force="scene", process=False)
        meshes = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)]
    except Exception as e:  # trimesh raises many types for bad files; report them all the same
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"{path}: not a readable {suffix} mesh ({first})") from None
    meshes = [m for m in meshes if len(m.faces)]
    if not meshes:
        raise ValueError(f"{path}: the file holds no triangles")
    rotation = (Y_UP_TO_Z_UP if config.up_axis == "y" else np.eye(3)) * config.scale
    raw = np.concatenate(
        [np.asarray(m.vertices)[np.asarray(m.faces)] @ rotation.T for m in meshes], axis=0
    )
    floors = tuple(find_floors(raw, headroom=config.agent_height))
    if not floors:
        raise ValueError(
            f"{path}: no floor (no upward-facing surface of at least {MIN_FLOOR_AREA:g} m^2)"
        )
    floor_z = _pick_floor(path, floors, config.floor_height)
    offset = np.array([0.0, 0.0, -floor_z])
    parts = tuple(
        _part(m.metadata.get("name") or f"{path.stem}_{k}", m, rotation, offset, path)
        for k, m in enumerate(meshes)
    )
    return MeshScene(
        scene_id or path.name,
        str(path),
        config,
        _file_digest(path),
        floor_z,
        floors,
        parts,
    )


def _pick_floor(path: Path, floors: tuple[tuple[float, float], ...], height: float | None) -> float:
    if height is None:
        return floors[0][0]
    z, _ = min(floors, key=lambda f: abs(f[0] - height))
    if abs(z - height) > FLOOR_MATCH:
        found = ", ".join(f"{h:.2f} m ({a:.0f} m^2)" for h, a in sorted(floors))
        raise ValueError(f"{path}: no floor at height {height:.2f} m (floors at {found})")
    return z


def load_scene_file(path: str | Path, config: MeshSceneConfig | None = None):
    """A scene from a file: a house JSON (``save_house``) or a mesh file (by suffix).

    Example:
        >>> scene = load_scene_file("house-0003.glb")      # doctest: +SKIP
    """
    from topovln.world.house_io import load_house

    path = Path(path)
    if path.suffix.lower() == ".json":
        return load_house(path)
    return load_mesh_scene(path, config)
