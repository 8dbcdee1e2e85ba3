"""Navigable space of a triangle mesh: floors, obstacles and the :class:`NavGrid` of one floor.

The mesh is in the world frame (z up, metres). A cell of the world-anchored lattice (the one
``NavGrid.from_house`` uses) is occupied when

- mesh surface lies over it between ``floor + step_height`` and ``floor + agent_height`` (the
  surface is sampled every half cell, each sample moved a hair into the solid it bounds, so a
  face lying on a cell boundary marks the cell inside it only, as a house box does), or
- looking down its centre from ``floor + step_height``, the first surface is not an upward face
  within ``FLOOR_TOLERANCE`` of the floor (no floor there), or a downward face at or above that
  floor (the centre is inside a solid standing on the floor: a wall, a cupboard).

Then occupied cells are inflated by the agent radius exactly as for a house. Floors are the
heights of upward faces whose next surface above is a ceiling (a downward face) at least the
agent's height up; the largest is the default, so a roof, the space between two storeys or a
table top is never taken for a floor.

Example:
    >>> import trimesh
    >>> room = trimesh.creation.box(bounds=[[0, 0, 0], [4, 3, 2.5]])
    >>> _ = room.invert()  # seen from inside: floor faces up, ceiling down
    >>> tri = room.triangles
    >>> find_floors(tri)[0][0], round(mesh_navgrid(tri, 0.0).navigable_area, 1)
    (0.0, 10.0)
"""

from __future__ import annotations

import math

import numpy as np

from topovln.world.navgrid import NavGrid, inflate, lattice_range

FLOOR_BIN = 0.02  # floor heights are found in bins of this many metres
FLOOR_TOLERANCE = 0.05  # an upward face this far below the floor still counts as floor
MIN_FLOOR_AREA = 1.0  # square metres a floor needs to be listed
MIN_FLOOR_SHARE = 0.1  # ... and this share of the largest floor's area (not a table top)
FLOOR_MATCH = 0.25  # a requested floor height matches a floor this close to it, metres
_INWARD = 1e-4  # metres a surface sample moves into its solid (float32 meshes stay exact)
_CHUNK = 2_000_000  # points per vectorised batch


def _lattice_window(
    vertices: np.ndarray, cell: float, pad: float
) -> tuple[tuple[int, int], tuple[int, int]]:
    lo, hi = vertices[:, :2].min(0), vertices[:, :2].max(0)
    kx0, kx1 = lattice_range(lo[0] - pad, hi[0] + pad, cell)
    ky0, ky1 = lattice_range(lo[1] - pad, hi[1] + pad, cell)
    return (kx0, ky0), (ky1 - ky0, kx1 - kx0)


def centre_hits(
    tri: np.ndarray, k0: tuple[int, int], shape: tuple[int, int], cell: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where vertical lines through the cell centres of a lattice window cross triangles.

    ``tri`` float [T, 3, 3]; returns (flat cell index [H], height z [H], upward [H] bool: the face
    normal points up) for every crossing. Vertical triangles never cross.
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    e1, e2 = b - a, c - a
    den = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]  # 2 x projected area, sign = normal z
    keep = np.abs(den) > 1e-12
    tri, a, e1, e2, den = tri[keep], a[keep], e1[keep], e2[keep], den[keep]
    lo, hi = tri[..., :2].min(1), tri[..., :2].max(1)
    # Lattice cell k has its centre at (k + 0.5) * cell.
    j0 = np.maximum(np.ceil(lo[:, 0] / cell - 0.5).astype(np.int64) - k0[0], 0)
    j1 = np.minimum(np.floor(hi[:, 0] / cell - 0.5).astype(np.int64) - k0[0], shape[1] - 1)
    i0 = np.maximum(np.ceil(lo[:, 1] / cell - 0.5).astype(np.int64) - k0[1], 0)
    i1 = np.minimum(np.floor(hi[:, 1] / cell - 0.5).astype(np.int64) - k0[1], shape[0] - 1)
    nj, ni = np.maximum(j1 - j0 + 1, 0), np.maximum(i1 - i0 + 1, 0)
    count = nj * ni
    out_cell, out_z, out_up = [], [], []
    start = 0
    while start < len(tri):
        # Triangles whose candidate cells fit one batch (at least one triangle).
        csum = np.cumsum(count[start:])
        stop = start + max(int(np.searchsorted(csum, _CHUNK, side="right")), 1)
        t = np.repeat(np.arange(start, stop), count[start:stop])
        if len(t):
            first = np.repeat(np.cumsum(count[start:stop]) - count[start:stop], count[start:stop])
            k = np.arange(len(t)) - first
            i = i0[t] + k // nj[t]
            j = j0[t] + k % nj[t]
            px = (j + k0[0] + 0.5) * cell - a[t, 0]
            py = (i + k0[1] + 0.5) * cell - a[t, 1]
            u = (px * e2[t, 1] - e2[t, 0] * py) / den[t]
            v = (e1[t, 0] * py - px * e1[t, 1]) / den[t]
            inside = (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9)
            t, i, j, u, v = t[inside], i[inside], j[inside], u[inside], v[inside]
            out_cell.append(i * shape[1] + j)
            out_z.append(a[t, 2] + u * e1[t, 2] + v * e2[t, 2])
            out_up.append(den[t] > 0)
        start = stop
    if not out_cell:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0, bool)
    return np.concatenate(out_cell), np.concatenate(out_z), np.concatenate(out_up)


def band_cells(
    tri: np.ndarray,
    z_lo: float,
    z_hi: float,
    k0: tuple[int, int],
    shape: tuple[int, int],
    cell: float,
) -> np.ndarray:
    """bool [ny, nx]: cells over which some triangle has surface strictly between ``z_lo`` and
    ``z_hi`` (each triangle sampled every ``cell / 2`` or closer, samples moved ``_INWARD`` into
    the solid behind the face and towards the triangle's centre)."""
    hit = np.zeros(shape, dtype=bool)
    z = tri[..., 2]
    tri = tri[(z.max(1) > z_lo) & (z.min(1) < z_hi)]
    if not len(tri):
        return hit
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nxy = normal[:, :2] / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(1)
    steps = np.maximum(np.ceil(edges / (cell / 2)).astype(np.int64), 1)
    for n in np.unique(steps):
        group = tri[steps == n]
        gxy = nxy[steps == n]
        ii, jj = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        ok = ii + jj <= n
        bary = np.stack([n - ii[ok] - jj[ok], ii[ok], jj[ok]], 1) / n  # [P, 3]
        per = max(_CHUNK // len(bary), 1)
        for s in range(0, len(group), per):
            g, gn = group[s : s + per], gxy[s : s + per]
            pts = np.einsum("pk,tkd->tpd", bary, g)  # [t, P, 3]
            towards = g.mean(1)[:, None, :2] - pts[..., :2]
            towards /= np.maximum(np.linalg.norm(towards, axis=2, keepdims=True), 1e-12)
            xy = pts[..., :2] + _INWARD * (towards - gn[:, None, :])
            inband = (pts[..., 2] > z_lo) & (pts[..., 2] < z_hi)
            xy = xy[inband]
            j = np.floor(xy[:, 0] / cell).astype(np.int64) - k0[0]
            i = np.floor(xy[:, 1] / cell).astype(np.int64) - k0[1]
            on = (i >= 0) & (i < shape[0]) & (j >= 0) & (j < shape[1])
            hit[i[on], j[on]] = True
    return hit


def find_floors(
    tri: np.ndarray, cell: float = 0.05, headroom: float = 1.5
) -> list[tuple[float, float]]:
    """(height, area m^2) of each floor, largest first: heights of upward faces (binned by
    ``FLOOR_BIN``) under a ceiling, the next surface above them a downward face at least
    ``headroom`` metres up, sampled on the cell centres of a ``cell`` lattice; floors under
    ``MIN_FLOOR_AREA`` or under ``MIN_FLOOR_SHARE`` of the largest are left out. When no upward
    face has a ceiling (a mesh without ceilings), every upward face counts."""
    k0, shape = _lattice_window(tri.reshape(-1, 3), cell, cell)
    flat, z, up = centre_hits(tri, k0, shape, cell)
    if not up.any():
        return []
    order = np.lexsort((z, flat))  # by cell, then upwards
    flat, z, up = flat[order], z[order], up[order]
    downs = np.flatnonzero(~up)
    # The first downward face above each hit in its own cell (+inf where there is none).
    above = np.full(len(z), np.inf)
    if len(downs):
        nxt = np.searchsorted(downs, np.arange(len(z)), side="right")
        k = downs[np.minimum(nxt, len(downs) - 1)]
        same = (nxt < len(downs)) & (flat[k] == flat)
        above[same] = z[k[same]]
    room = (above - z)[up]
    covered = np.isfinite(room) & (room >= headroom)
    zs = z[up][covered] if covered.any() else z[up]
    bins = np.floor(zs / FLOOR_BIN + 0.5).astype(np.int64)
    values, counts = np.unique(bins, return_counts=True)
    floors = []
    for value, count in zip(values, counts, strict=True):
        area = float(count) * cell * cell
        if area >= MIN_FLOOR_AREA:
            floors.append((float(np.median(zs[bins == value])), area))
    floors = sorted(floors, key=lambda f: -f[1])
    return [f for f in floors if f[1] >= MIN_FLOOR_SHARE * floors[0][1]] if floors else []


def mesh_navgrid(
    tri: np.ndarray,
    floor: float,
    cell: float = 0.05,
    agent_radius: float = 0.18,
    step_height: float = 0.15,
    agent_height: float = 1.5,
) -> NavGrid:
    """The :class:`NavGrid` of the floor at height ``floor`` of the triangles ``tri`` [T, 3, 3]
    (world frame, z up); see the module docstring for the rule."""
    if not cell > 0:
        raise ValueError(f"cell must be > 0 metres, got {cell}")
    if agent_radius < 0:
        raise ValueError(f"agent_radius must be >= 0 metres, got {agent_radius}")
    tri = np.asarray(tri, dtype=np.float64)
    k0, shape = _lattice_window(tri.reshape(-1, 3), cell, agent_radius + 2 * cell)
    low = floor + step_height
    occupied = band_cells(tri, low, floor + agent_height, k0, shape, cell)
    below = tri[tri[..., 2].min(1) <= low]
    flat, z, up = centre_hits(below, k0, shape, cell)
    keep = z <= low
    flat, z, up = flat[keep], z[keep], up[keep]
    n = shape[0] * shape[1]
    top_up, top_down = np.full(n, -np.inf), np.full(n, -np.inf)
    np.maximum.at(top_up, flat[up], z[up])
    np.maximum.at(top_down, flat[~up], z[~up])
    on_floor = top_up >= floor - FLOOR_TOLERANCE
    inside = top_down >= top_up - 1e-3
    occupied |= (~on_floor | inside).reshape(shape)
    origin = ((k0[0] + 0.5) * cell, (k0[1] + 0.5) * cell)
    return NavGrid(inflate(occupied, cell, agent_radius), origin, cell, agent_radius, occupied)


def grid_iou(a: NavGrid, b: NavGrid) -> float:
    """Intersection over union of the free cells of two grids on the same lattice."""
    if not math.isclose(a.cell, b.cell):
        raise ValueError(f"grids have different cells: {a.cell} and {b.cell}")
    # Lattice offset of b's cell (0, 0) in a's indices, then compare on the union window.
    dj = round((b.origin[0] - a.origin[0]) / a.cell)
    di = round((b.origin[1] - a.origin[1]) / a.cell)
    i0, j0 = min(0, di), min(0, dj)
    i1 = max(a.shape[0], di + b.shape[0])
    j1 = max(a.shape[1], dj + b.shape[1])
    fa = np.zeros((i1 - i0, j1 - j0), bool)
    fb = np.zeros_like(fa)
    fa[-i0 : -i0 + a.shape[0], -j0 : -j0 + a.shape[1]] = a.free
    fb[di - i0 : di - i0 + b.shape[0], dj - j0 : dj - j0 + b.shape[1]] = b.free
    union = (fa | fb).sum()
    return float((fa & fb).sum() / union) if union else 1.0
