"""Navigation metrics: the worked nDTW example of the notes, SPL, SR / OS / NE, intervals."""

import math

import numpy as np
import pytest

from topovln.evaluate.metrics import (
    EpisodeMetrics,
    bootstrap_interval,
    dtw,
    episode_metrics,
    ndtw,
    path_length,
    spl,
    summarize,
    wilson_interval,
)

QUERY = [(0, 0), (1, 0), (2, 0), (3, 0)]
REFERENCE = [(0, 0), (1, 0), (2, 1), (3, 2)]


def test_worked_dtw_example_from_the_notes():
    assert dtw(QUERY, REFERENCE) == pytest.approx(3.0)
    assert ndtw(QUERY, REFERENCE) == pytest.approx(math.exp(-3 / 12))
    assert round(ndtw(QUERY, REFERENCE), 4) == 0.7788


def test_dtw_takes_the_cheapest_warping_not_the_diagonal():
    # Repeating the first point costs nothing extra when the query lingers there.
    assert dtw([(0, 0), (0, 0), (1, 0)], [(0, 0), (1, 0)]) == 0.0
    assert ndtw(REFERENCE, REFERENCE) == 1.0
    with pytest.raises(ValueError, match="empty"):
        dtw([], REFERENCE)


def test_spl_and_path_length():
    assert path_length([(0, 0), (3, 4), (3, 5)]) == pytest.approx(6.0)
    assert spl(True, 4.0, 8.0) == 0.5
    assert spl(True, 4.0, 3.0) == 1.0  # a shorter path than the geodesic counts as optimal
    assert spl(False, 4.0, 4.0) == 0.0
    with pytest.raises(ValueError, match="shortest"):
        spl(True, 0.0, 1.0)


def test_episode_metrics_success_oracle_and_error():
    xy = [(0, 0), (5, 0), (10, 0)]
    m = episode_metrics(xy, [10.0, 2.0, 4.0], xy, shortest=10.0)
    assert (m.ne, m.sr, m.os) == (4.0, 0.0, 1.0)  # passed within 3 m, stopped 4 m away
    assert m.spl == 0.0 and m.sdtw == 0.0 and m.ndtw == 1.0
    m = episode_metrics(xy, [10.0, 6.0, 2.9], xy, shortest=8.0)
    assert (m.sr, m.os, m.spl) == (1.0, 1.0, 0.8)
    assert m.sdtw == m.ndtw
    with pytest.raises(ValueError, match="one per position"):
        episode_metrics(xy, [1.0], xy, shortest=1.0)


def test_wilson_interval_matches_the_closed_form():
    k, n, z = 30, 100, 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(centre - half) and hi == pytest.approx(centre + half)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    with pytest.raises(ValueError, match="11 successes out of 10"):
        wilson_interval(11, 10)


def test_bootstrap_is_seeded_and_covers_the_mean():
    values = np.random.default_rng(0).normal(5.0, 1.0, 200)
    a = bootstrap_interval(values, np.random.default_rng(1), resamples=500)
    b = bootstrap_interval(values, np.random.default_rng(1), resamples=500)
    assert a == b
    assert a[0] < values.mean() < a[1] and a[1] - a[0] < 0.5
    assert bootstrap_interval([2.0, 2.0], np.random.default_rng(0)) == (2.0, 2.0)


def test_summarize_reports_means_intervals_and_dropped_metrics():
    eps = [
        EpisodeMetrics(ne=d, sr=float(d < 3), os=1.0, spl=0.5, ndtw=0.5, sdtw=0.2, path_length=4.0)
        for d in (1.0, 2.0, 5.0, 7.0)
    ]
    out = summarize(eps, np.random.default_rng(0), resamples=200)
    assert out["episodes"] == 4 and out["sr"] == 0.5 and out["ne"] == 3.75
    assert out["sr_ci"] == list(wilson_interval(2, 4))
    assert out["ne_ci"][0] < 3.75 < out["ne_ci"][1]
    only_os = summarize(eps, np.random.default_rng(0), keep=lambda name: name == "os")
    assert only_os["sr"] is None and only_os["ne_ci"] is None and only_os["os"] == 1.0
