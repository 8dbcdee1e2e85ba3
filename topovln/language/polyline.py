"""Arc-length arithmetic on a 2-D polyline (world x, y metres): the only geometry the generator and
the grounding checker share; each does its own reasoning (turns, rooms, sides) on top of it."""

from __future__ import annotations

import numpy as np


def as_path(path: np.ndarray, name: str = "path") -> np.ndarray:
    """``path`` as float64 (N, 2), N >= 2, finite, with positive length; else ValueError."""
    p = np.asarray(path, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
        raise ValueError(f"{name}: expected an (N, 2) polyline with N >= 2, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: polyline has non-finite coordinates")
    if arc_lengths(p)[-1] <= 1e-6:
        raise ValueError(f"{name}: polyline has zero length")
    return p


def arc_lengths(path: np.ndarray) -> np.ndarray:
    """Cumulative arc length at each vertex, starting at 0."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])


def point_at(path: np.ndarray, cum: np.ndarray, s: float | np.ndarray) -> np.ndarray:
    """Point(s) at arc length ``s`` (clamped to the path), linear between vertices."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, cum[-1])
    return np.stack([np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])], axis=-1)


def resample(path: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` metres along the path, the last vertex included; returns
    (points (M, 2), their arc lengths (M,))."""
    cum = arc_lengths(path)
    s = np.append(np.arange(0.0, cum[-1], step), cum[-1])
    return point_at(path, cum, s), s


def nearest_vertex(path: np.ndarray, xy: np.ndarray) -> int:
    """Index of the vertex of ``path`` nearest to ``xy``."""
    return int(np.argmin(np.linalg.norm(path - np.asarray(xy), axis=1)))


def rect_distance(points: np.ndarray, rect: tuple[float, float, float, float]) -> np.ndarray:
    """Distance from each of ``points`` (M, 2) to the axis-aligned rectangle (x0, y0, x1, y1);
    0 inside."""
    x0, y0, x1, y1 = rect
    dx = np.maximum(np.maximum(x0 - points[:, 0], points[:, 0] - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - points[:, 1], points[:, 1] - y1), 0.0)
    return np.hypot(dx, dy)


def cross2(d: np.ndarray, v: np.ndarray) -> float:
    """z of the cross product d x v: > 0 when ``v`` lies to the left of direction ``d``."""
    return float(d[0] * v[1] - d[1] * v[0])
