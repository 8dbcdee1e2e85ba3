"""Write a house as a textured mesh file (.glb, y up as Habitat's scenes), from the very
surfaces the simulator renders (:func:`topovln.sim.scene.house_parts`).

Each semantic class is one glTF node named ``semantic_<id>`` with a PBR material: the palette
as its base-colour texture (8 bits a channel, so colours round to 1/255) and as its
metallic-roughness texture (roughness in green, as glTF keeps it), metallic 0.

Example:
    >>> export_house(generate_house(seed=3), "house-0003.glb")        # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from topovln.io import atomic_write_bytes
from topovln.sim.scene import house_parts
from topovln.world.house import House
from topovln.world.mesh_scene import Y_UP_TO_Z_UP, MeshPart

Z_UP_TO_Y_UP = Y_UP_TO_Z_UP.T  # the inverse rotation


def _to_uint8(texture: np.ndarray) -> np.ndarray:
    if texture.dtype == np.uint8:
        return texture
    return np.clip(np.rint(texture * 255.0), 0, 255).astype(np.uint8)


def _trimesh(part: MeshPart, images: dict[int, object]):
    """``part`` as a y-up trimesh mesh with a PBR material; images shared between parts are
    encoded once."""
    import trimesh
    from PIL import Image

    def image(arr: np.ndarray | None):
        if arr is None:
            return None
        if id(arr) not in images:
            images[id(arr)] = Image.fromarray(_to_uint8(arr), "RGBA")
        return images[id(arr)]

    rough = None
    if part.roughness_texture is not None:
        r = _to_uint8(part.roughness_texture)
        rough = np.stack([np.zeros_like(r[..., 0]), r[..., 0], np.zeros_like(r[..., 0])], -1)
        rough = np.concatenate([rough, np.full_like(r[..., :1], 255)], -1)
    material = trimesh.visual.material.PBRMaterial(
        name=part.name,
        baseColorFactor=[int(round(c * 255)) for c in part.base_color],
        baseColorTexture=image(part.texture),
        metallicRoughnessTexture=None if rough is None else image(rough),
        metallicFactor=float(part.metallic),
        roughnessFactor=1.0 if rough is not None else float(part.roughness),
    )
    uv = None
    if part.uv is not None:  # trimesh's v runs up from the image's last row
        uv = np.stack([part.uv[:, 0], 1.0 - part.uv[:, 1]], 1)
    mesh = trimesh.Trimesh(
        vertices=np.asarray(part.vertices, np.float64) @ Z_UP_TO_Y_UP.T,
        faces=np.asarray(part.triangles, np.int64),
        vertex_normals=np.asarray(part.normals, np.float64) @ Z_UP_TO_Y_UP.T,
        visual=trimesh.visual.TextureVisuals(uv=uv, material=material),
        process=False,
    )
    if not part.obstacle:  # written as the glTF mesh's extras, read back by load_mesh_scene
        mesh.metadata["obstacle"] = False
    return mesh


def export_house(house: House, path: str | Path) -> Path:
    """Write ``house`` as a binary glTF (.glb) file, y up, atomically; returns the path."""
    import trimesh

    path = Path(path)
    if path.suffix.lower() != ".glb":
        raise ValueError(f"{path}: the export writes .glb files (got {path.suffix or 'no suffix'})")
    images: dict[int, object] = {}
    scene = trimesh.Scene()
    for part in house_parts(house):
        scene.add_geometry(_trimesh(part, images), node_name=part.name, geom_name=part.name)
    data = scene.export(file_type="glb", include_normals=True)
    atomic_write_bytes(path, data)
    return path
