"""Triangle meshes of box / cylinder / sphere parts, merged per material.

A CPU rasteriser pays per draw call far more than per triangle (measured: 400 small boxes as
separate shapes render 5x slower than the same boxes as one mesh), so the scene merges every part
that shares a material and a semantic id into one mesh. Triangles wind counter-clockwise seen from
outside, with outward normals (flat for box faces and caps, smooth for round surfaces).
Merged meshes keep the triangle count modest as well: a generated house has about 10k triangles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from topovln.sim.furniture import Part

# Segments around a round part: small parts (knobs, handles) cover a few pixels at most, and
# triangles cost time on a CPU rasteriser, so they get a coarser tessellation.
SMALL_RADIUS = 0.05
ROUND_SEGMENTS = {"small": 8, "large": 12}


def _segments(radius: float) -> int:
    return ROUND_SEGMENTS["small" if radius < SMALL_RADIUS else "large"]


@dataclass
class Mesh:
    """``vertices`` float32 [V, 3], ``normals`` float32 [V, 3], ``triangles`` uint32 [T, 3]."""

    vertices: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray

    @staticmethod
    def concat(meshes: list[Mesh]) -> Mesh:
        offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
        return Mesh(
            np.concatenate([m.vertices for m in meshes]).astype(np.float32),
            np.concatenate([m.normals for m in meshes]).astype(np.float32),
            np.concatenate([m.triangles + o for m, o in zip(meshes, offsets, strict=True)]).astype(
                np.uint32
            ),
        )

    def transformed(self, yaw: float, offset: tuple[float, float, float]) -> Mesh:
        """This mesh rotated by ``yaw`` about +z, then moved by ``offset``."""
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return Mesh(
            self.vertices @ rot.T + np.asarray(offset), self.normals @ rot.T, self.triangles
        )


def _quad_triangles(n_quads: int) -> np.ndarray:
    base = 4 * np.arange(n_quads)[:, None]
    return np.concatenate([base + [0, 1, 2], base + [0, 2, 3]]).astype(np.int64)


def box_mesh(centre: np.ndarray, half: np.ndarray) -> Mesh:
    """Axis-aligned box: 6 faces of 4 vertices each."""
    verts, norms = [], []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            # Corners ordered counter-clockwise around the outward normal.
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = n.copy()
                p[u], p[v] = (a, b) if sign > 0 else (b, a)
                verts.append(p)
                norms.append(n)
    verts = np.asarray(verts) * half + centre
    return Mesh(verts, np.asarray(norms), _quad_triangles(6))


def cylinder_mesh(centre: np.ndarray, radius: float, half_length: float, axis: str) -> Mesh:
    """Cylinder along local ``axis`` ("z" or "y"): side quads with smooth normals and two caps."""
    k = _segments(radius)
    ang = 2 * math.pi * np.arange(k) / k
    ring = np.stack([np.cos(ang), np.sin(ang), np.zeros(k)], 1)
    side_v, side_n = [], []
    for i in range(k):
        for r, z in ((i, -1), ((i + 1) % k, -1), ((i + 1) % k, 1), (i, 1)):
            side_v.append(ring[r] * radius + [0.0, 0.0, z * half_length])
            side_n.append(ring[r])
    side_t = _quad_triangles(k)
    caps_v, caps_n, caps_t = [], [], []
    for z in (1.0, -1.0):
        start = 4 * k + len(caps_v)
        caps_v.append([0.0, 0.0, z * half_length])
        caps_v += list(ring * radius + [0, 0, z * half_length])
        caps_n += [[0.0, 0.0, z]] * (k + 1)
        for i in range(k):
            a, b = start + 1 + i, start + 1 + (i + 1) % k
            caps_t.append([start, a, b] if z > 0 else [start, b, a])
    mesh = Mesh(
        np.asarray(side_v + caps_v, dtype=float),
        np.asarray(side_n + caps_n, dtype=float),
        np.concatenate([side_t, np.asarray(caps_t)]),
    )
    if axis == "y":  # rotate local z onto y: (x, y, z) -> (x, -z, y)
        rot = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
        mesh = Mesh(mesh.vertices @ rot.T, mesh.normals @ rot.T, mesh.triangles)
    elif axis != "z":
        raise ValueError(f"cylinder axis {axis!r} is not 'z' or 'y'")
    mesh.vertices = mesh.vertices + centre
    return mesh


def sphere_mesh(centre: np.ndarray, radius: float) -> Mesh:
    """UV sphere with smooth normals."""
    segs = _segments(radius)
    rings = segs // 2
    theta = np.linspace(0, math.pi, rings + 1)[:, None]  # from the north pole
    phi = np.linspace(0, 2 * math.pi, segs + 1)[None, :]
    n = np.stack(
        np.broadcast_arrays(
            np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)
        ),
        -1,
    ).reshape(-1, 3)
    idx = np.arange((rings + 1) * (segs + 1)).reshape(rings + 1, segs + 1)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return Mesh(n * radius + centre, n, tris)


def part_mesh(part: Part) -> Mesh:
    """Mesh of one furniture or structure part, in the part's frame."""
    centre = np.asarray(part.centre, dtype=float)
    if part.shape == "box":
        return box_mesh(centre, np.asarray(part.size, dtype=float))
    if part.shape == "cylinder":
        return cylinder_mesh(centre, part.size[0], part.size[1], part.axis)
    if part.shape == "sphere":
        return sphere_mesh(centre, part.size[0])
    raise ValueError(f"part shape {part.shape!r} is not box, cylinder or sphere")
