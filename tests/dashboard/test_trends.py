"""Down-sampling keeps every exceedance; prognosis against hand-computed lines; glyphs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navhealth.dashboard.trends import downsample, prognosis, segment_start, sparkline


def test_downsample_keeps_every_point_beyond_tolerance():
    rng = np.random.default_rng(7)
    y = rng.normal(1.0, 0.3, 5000)
    spikes = rng.choice(5000, 40, replace=False)
    y[spikes] = 5.0 + rng.random(40)
    y[123] = -9.0  # below the lower band edge
    keep = downsample(y.tolist(), max_points=200, lo=-3.0, hi=4.0)
    assert set(np.flatnonzero(y > 4.0)) <= set(keep)
    assert 123 in keep and 0 in keep and 4999 in keep
    assert len(keep) <= 200 + 40 + 1 + 2
    assert keep == sorted(set(keep))
    # each bucket's extremes are there: the max and min of the whole series survive
    assert int(np.argmax(y)) in keep and int(np.argmin(y)) in keep


def test_downsample_short_series_and_missing_values():
    assert downsample([1.0, None, 3.0], max_points=10) == [0, 1, 2]
    y = [None] * 100 + [2.0] * 100
    keep = downsample(y, max_points=20, hi=1.0)
    assert set(range(100, 200)) <= set(keep)
    with pytest.raises(ValueError):
        downsample([1.0], max_points=1)


def test_prognosis_exact_line():
    # y = 2 + 0.5 h exactly: at h = 10 the value is 7; the limit 12 is 10 h away, no spread
    h = [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    y = [2.0 + 0.5 * x for x in h]
    p = prognosis(h, y, [("degraded", 12.0), ("failed", 20.0)])
    assert p.status == "to_limit" and p.limit_name == "degraded"
    assert p.hours == pytest.approx(10.0) and p.slope == pytest.approx(0.5)
    assert p.hours_lo == pytest.approx(10.0) and p.hours_hi == pytest.approx(10.0)


def test_prognosis_noisy_line_interval_by_hand():
    h = [0.0, 1.0, 2.0, 3.0, 4.0]
    y = [1.0, 2.2, 2.8, 4.1, 4.9]
    # hand computation: xm = 2, sxx = 10, sxy = (-2)(-2) + (-1)(-0.8) + 0 + 1(1.1) + 2(1.9) = 9.7
    # (ym = 3.0) -> slope 0.97, intercept 1.06; residuals -0.06, 0.17, -0.20, 0.13, -0.04
    # s2 = 0.091/3, se = sqrt(s2/10); now = 1.06 + 0.97*4 = 4.94; gap to 10 = 5.06
    slope, se = 0.97, math.sqrt((0.06**2 + 0.17**2 + 0.2**2 + 0.13**2 + 0.04**2) / 3 / 10)
    t = 3.182446305284263  # t_{0.975, 3}
    p = prognosis(h, y, [("failed", 10.0)])
    assert p.status == "to_limit"
    assert p.slope == pytest.approx(slope) and p.slope_se == pytest.approx(se)
    assert p.hours == pytest.approx(5.06 / 0.97)
    # the interval: hours (from h = 4) where the line's 95 % band contains the limit, found
    # here by brute force on a fine grid of the band inequality written out by hand
    s2 = se**2 * 10
    grid = np.linspace(4.0, 40.0, 360_001)
    band = t * np.sqrt(s2 * (1 / 5 + (grid - 2.0) ** 2 / 10))
    inside = grid[np.abs(10.0 - (1.06 + 0.97 * grid)) <= band]
    assert p.hours_lo == pytest.approx(inside.min() - 4.0, abs=2e-4)
    assert p.hours_hi == pytest.approx(inside.max() - 4.0, abs=2e-4)
    # wider than the slope-only interval on the short side (the intercept is uncertain too)
    assert p.hours_lo < 5.06 / (slope + t * se)


def test_prognosis_interval_covers_the_true_crossing_95_percent():
    """Monte Carlo on straight lines with Gaussian scatter (closed-form truth): the interval
    contains the true crossing hour in 95 % of the significant cases, within binomial error."""
    rng = np.random.default_rng(2024)
    hits = trials = 0
    h = np.arange(8) * 1.5
    for _ in range(4000):
        a, b, sd = rng.uniform(-1, 1), rng.uniform(0.05, 0.3), rng.uniform(0.2, 0.6)
        y = a + b * h + rng.normal(0.0, sd, h.size)
        p = prognosis(h.tolist(), y.tolist(), [("failed", 6.0)])
        if p.status != "to_limit":
            continue
        trials += 1
        true_left = (6.0 - a) / b - h[-1]
        hits += p.hours_lo <= true_left <= p.hours_hi
    assert trials > 2000
    cover = hits / trials
    assert abs(cover - 0.95) < 3 * math.sqrt(0.95 * 0.05 / trials) + 0.01, cover


def test_bias_prognosis_both_directions():
    from navhealth.dashboard.trends import bias_prognosis

    h = [0.0, 2.0, 4.0, 6.0, 8.0]
    up = bias_prognosis(h, [0.1, 0.5, 0.9, 1.3, 1.7], 3.0)
    down = bias_prognosis(h, [-0.1, -0.5, -0.9, -1.3, -1.7], 3.0)
    assert up.status == down.status == "to_limit"
    assert up.hours == pytest.approx(down.hours) == pytest.approx((3.0 - 1.7) / 0.2)
    assert down.slope == pytest.approx(-0.2) and down.limit == -3.0
    assert bias_prognosis(h, [0.0, 0.1, -0.1, 0.05, -3.2], 3.0).status == "beyond"


def test_prognosis_no_trend_beyond_and_too_few():
    flat = prognosis([0, 1, 2, 3, 4, 5], [3.0, 3.2, 2.9, 3.1, 3.0, 2.95], [("failed", 10.0)])
    assert flat.status == "no_trend" and flat.hours is None
    falling = prognosis([0, 1, 2, 3], [5.0, 4.0, 3.0, 2.0], [("failed", 10.0)])
    assert falling.status == "no_trend"
    beyond = prognosis([0, 1, 2, 3], [1.0, 2.0, 3.0, 11.0], [("degraded", 5.0), ("failed", 10.0)])
    assert beyond.status == "beyond" and beyond.limit_name == "failed"
    few = prognosis([0, 1, 2], [1.0, 2.0, 3.0], [("failed", 10.0)])
    assert few.status == "too_few"
    # the window keeps only the last points: an old jump does not make a trend
    p = prognosis(list(range(12)), [0.0] * 4 + [5.0] * 8, [("failed", 10.0)], window=8)
    assert p.status == "no_trend" and p.n == 8


def test_segment_start_after_replacement():
    assert segment_start([0.0, 1.0, 2.0, 3.0], []) == 0
    assert segment_start([0.0, 1.0, 2.0, 3.0], [1.5]) == 2
    assert segment_start([0.0, 1.0], [0.5, 5.0]) == 2


def test_sparkline_scales_into_box():
    pts = sparkline([1.0, None, 3.0, 2.0], width=30, height=10)
    assert pts == "0.0,9.0 20.0,1.0 30.0,5.0"
    assert sparkline([]) == "" and sparkline([2.0]) == "40.0,9.0"
