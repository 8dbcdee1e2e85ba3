"""The oracle reachability estimator of appendix A.2 and the edge categories of section 3.1.

RE(p1, p2) = LOS(p1, p2) * max((d_sp - |p1 - p2|) / d_sp, 0), with line of sight on the
navigation grid: the straight segment between the two points stays in navigable space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topovln.world.navgrid import NavGrid

N_DIRECTIONS = 8
DISTANCE_BINS = (2.0, 5.0)  # metres: [0, 2), [2, 5), [5, inf)
N_EDGE_CATEGORIES = N_DIRECTIONS * (len(DISTANCE_BINS) + 1)


@dataclass(frozen=True)
class ReachabilityConfig:
    """Parameters of the oracle reachability estimator (paper defaults)."""

    d_sp: float = 4.0
    """Sparsity distance (m): reachability falls linearly to 0 at this distance."""
    p_sparse: float = 0.0
    """Minimum reachability of any edge (and of the points a node may skip when sparsifying)."""
    p_merge: float = 0.5
    """Nodes with reachability above this are merged (0.5 with d_sp 4 m: within 2 m)."""

    def __post_init__(self) -> None:
        if self.d_sp <= 0:
            raise ValueError(f"ReachabilityConfig.d_sp={self.d_sp!r}: must be > 0")
        for name in ("p_sparse", "p_merge"):
            v = getattr(self, name)
            if not 0.0 <= v < 1.0:
                raise ValueError(f"ReachabilityConfig.{name}={v!r}: must be in [0, 1)")
        if self.p_merge < self.p_sparse:
            raise ValueError(
                f"ReachabilityConfig.p_merge={self.p_merge!r} must be >= p_sparse={self.p_sparse!r}"
            )


def line_of_sight(grid: NavGrid, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether each straight segment a[i] -> b[i] stays in navigable space (vectorised).

    ``a`` and ``b`` are [..., 2] world points. Each segment is sampled every quarter cell on its
    own (so the answer for a segment never depends on what else is in the batch).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a, b = np.broadcast_arrays(a, b)
    flat_a, flat_b = a.reshape(-1, 2), b.reshape(-1, 2)
    if len(flat_a) == 0:
        return np.zeros(a.shape[:-1], dtype=bool)
    counts = np.ceil(np.linalg.norm(flat_b - flat_a, axis=1) / (grid.cell / 4)).astype(int) + 1
    counts = np.maximum(counts, 2)
    k = np.arange(counts.max())[None, :]
    t = (np.minimum(k, counts[:, None] - 1) / (counts[:, None] - 1))[..., None]
    pts = flat_a[:, None, :] + t * (flat_b - flat_a)[:, None, :]
    ij = grid.to_cell(pts)
    ny, nx = grid.free.shape
    inside = (ij[..., 0] >= 0) & (ij[..., 0] < ny) & (ij[..., 1] >= 0) & (ij[..., 1] < nx)
    ok = np.zeros(ij.shape[:2], dtype=bool)
    ok[inside] = grid.free[ij[..., 0][inside], ij[..., 1][inside]]
    return ok.all(axis=1).reshape(a.shape[:-1])


def reachability(grid: NavGrid, a: np.ndarray, b: np.ndarray, d_sp: float) -> np.ndarray:
    """RE(a[i], b[i]) for [..., 2] arrays of world points."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    dist = np.linalg.norm(b - a, axis=-1)
    falloff = np.maximum((d_sp - dist) / d_sp, 0.0)
    near = falloff > 0
    los = np.zeros(dist.shape, dtype=bool)
    if near.any():
        aa, bb = np.broadcast_arrays(a, b)
        los[near] = line_of_sight(grid, aa[near], bb[near])
    return np.where(los, falloff, 0.0)


def pairwise_reachability(grid: NavGrid, points: np.ndarray, d_sp: float) -> np.ndarray:
    """Symmetric [N, N] matrix of RE between all points (0 on the diagonal)."""
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    re = np.zeros((n, n))
    iu, ju = np.triu_indices(n, k=1)
    if len(iu):
        re[iu, ju] = reachability(grid, points[iu], points[ju], d_sp)
        re[ju, iu] = re[iu, ju]
    return re


def edge_category(src: np.ndarray, dst: np.ndarray, frame_yaw: float = 0.0) -> np.ndarray:
    """Category (0..23) of directed edges: direction bin * 3 + distance bin.

    Direction bin ``b`` (0..7) is centred on yaw ``frame_yaw + b * 45`` degrees (ccw from +x;
    ``frame_yaw`` 0: the map's global frame, an agent's heading: its egocentric frame, bin 0
    straight ahead and bin 2 to its left); distance bins are 0-2 m, 2-5 m and over 5 m.
    """
    d = np.asarray(dst, dtype=np.float64) - np.asarray(src, dtype=np.float64)
    yaw = np.arctan2(d[..., 1], d[..., 0]) - frame_yaw
    direction = np.floor(yaw / (2 * np.pi / N_DIRECTIONS) + 0.5).astype(np.int64) % N_DIRECTIONS
    dist_bin = np.digitize(np.linalg.norm(d, axis=-1), DISTANCE_BINS)
    return direction * (len(DISTANCE_BINS) + 1) + dist_bin


def category_parts(category: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(direction bin, distance bin) of edge categories."""
    category = np.asarray(category)
    return category // (len(DISTANCE_BINS) + 1), category % (len(DISTANCE_BINS) + 1)
