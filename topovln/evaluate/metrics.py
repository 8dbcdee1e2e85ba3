"""Navigation metrics (VLN-CE / Anderson et al. 2018) and their confidence intervals.

Per episode: NE (geodesic metres from the final position to the goal), SR (NE < radius), OS
(some visited position within radius of the goal, geodesically), SPL, nDTW and SDTW (Ilharco
et al. 2019, Euclidean point distances, d_th = 3 m). Over episodes: means with 95% intervals
(Wilson for rates, percentile bootstrap for NE and the other averages).

Example:
    >>> round(ndtw([(0, 0), (1, 0), (2, 0), (3, 0)], [(0, 0), (1, 0), (2, 1), (3, 2)]), 4)
    0.7788
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

SUCCESS_RADIUS = 3.0  # metres (VLN-CE)
DTW_THRESHOLD = 3.0  # metres, nDTW's d_th


def path_length(xy: np.ndarray | Sequence[Sequence[float]]) -> float:
    """Sum of the Euclidean lengths of consecutive segments of points (N, 2)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def spl(success: bool, shortest: float, taken: float) -> float:
    """Success weighted by path length: S * l / max(p, l)."""
    if not shortest > 0:
        raise ValueError(f"spl: shortest path length {shortest!r} must be > 0")
    return float(success) * shortest / max(taken, shortest)


def dtw(query: np.ndarray | Sequence, reference: np.ndarray | Sequence) -> float:
    """Dynamic time warping cost between point sequences (Euclidean point distance)."""
    q = np.asarray(query, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(reference, dtype=np.float64).reshape(-1, 2)
    if not len(q) or not len(r):
        raise ValueError(f"dtw: empty sequence (query {len(q)}, reference {len(r)} points)")
    d = np.linalg.norm(q[:, None] - r[None], axis=-1)
    acc = np.full((len(q) + 1, len(r) + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, len(q) + 1):
        for j in range(1, len(r) + 1):
            acc[i, j] = d[i - 1, j - 1] + min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
    return float(acc[-1, -1])


def ndtw(
    query: np.ndarray | Sequence, reference: np.ndarray | Sequence, threshold: float = DTW_THRESHOLD
) -> float:
    """Normalised DTW: exp(-DTW / (|reference| * threshold))."""
    n_ref = len(np.asarray(reference, dtype=np.float64).reshape(-1, 2))
    return math.exp(-dtw(query, reference) / (n_ref * threshold))


@dataclass(frozen=True)
class EpisodeMetrics:
    """One episode's outcome; `sr`, `os`, `spl` are 0/1-valued or fractions."""

    ne: float
    sr: float
    os: float
    spl: float
    ndtw: float
    sdtw: float
    path_length: float


def episode_metrics(
    positions: np.ndarray | Sequence,
    goal_distances: np.ndarray | Sequence[float],
    reference: np.ndarray | Sequence,
    shortest: float,
    radius: float = SUCCESS_RADIUS,
) -> EpisodeMetrics:
    """Metrics of a trajectory `positions` (N, 2) whose geodesic distances to the goal are
    `goal_distances` (N,); `reference` is the ground-truth path, `shortest` the geodesic
    start-goal distance."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    dist = np.asarray(goal_distances, dtype=np.float64)
    if len(dist) != len(positions) or not len(dist):
        raise ValueError(
            f"episode_metrics: {len(positions)} positions but {len(dist)} goal "
            "distances (need one per position, at least one)"
        )
    ne = float(dist[-1])
    success = ne < radius
    length = path_length(positions)
    nd = ndtw(positions, reference)
    return EpisodeMetrics(
        ne=ne,
        sr=float(success),
        os=float((dist < radius).any()),
        spl=spl(success, shortest, length),
        ndtw=nd,
        sdtw=float(success) * nd,
        path_length=length,
    )


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a rate of `successes` out of `n`."""
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"wilson_interval: {successes} successes out of {n}")
    ci = stats.binomtest(int(successes), int(n)).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


def paired_sign_test(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar test of two methods on the same episodes: ``only_a`` episodes
    succeed with A alone, ``only_b`` with B alone; the p-value of "equally good" (1.0 when no
    episode tells them apart)."""
    if only_a < 0 or only_b < 0:
        raise ValueError(f"paired_sign_test: counts {only_a}, {only_b} must be >= 0")
    if not only_a + only_b:
        return 1.0
    return float(stats.binomtest(int(only_a), int(only_a + only_b)).pvalue)


def bootstrap_interval(
    values: np.ndarray | Sequence[float],
    rng: np.random.Generator,
    confidence: float = 0.95,
    resamples: int = 2000,
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of `values` (a single value gives a point)."""
    v = np.asarray(values, dtype=np.float64)
    if not len(v):
        raise ValueError("bootstrap_interval: no values")
    if len(v) == 1 or np.all(v == v[0]):
        return float(v.mean()), float(v.mean())
    res = stats.bootstrap(
        (v,),
        np.mean,
        n_resamples=resamples,
        confidence_level=confidence,
        method="percentile",
        rng=rng,
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


RATES = ("sr", "os")  # 0/1 per episode: Wilson intervals


def summarize(
    episodes: Sequence[EpisodeMetrics],
    rng: np.random.Generator,
    confidence: float = 0.95,
    resamples: int = 2000,
    keep: Callable[[str], bool] = lambda name: True,
) -> dict[str, float | list[float] | int | None]:
    """Means of the per-episode metrics with `<name>_ci` = [low, high]; `episodes`: the count.
    Metrics for which `keep(name)` is False are reported as None (with a None interval)."""
    if not episodes:
        raise ValueError("summarize: no episodes")
    out: dict[str, float | list[float] | int | None] = {"episodes": len(episodes)}
    for name in asdict(episodes[0]):
        if not keep(name):
            out[name], out[f"{name}_ci"] = None, None
            continue
        values = np.array([getattr(e, name) for e in episodes], dtype=np.float64)
        out[name] = float(values.mean())
        if name in RATES:
            lo, hi = wilson_interval(int(values.sum()), len(values), confidence)
        else:
            lo, hi = bootstrap_interval(values, rng, confidence, resamples)
        out[f"{name}_ci"] = [lo, hi]
    return out
