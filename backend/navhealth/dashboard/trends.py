"""Trend arithmetic of the dashboard (pure): down-sampling, prognosis, trend glyphs.

* :func:`downsample` reduces a per-flight series to about ``max_points`` by keeping each
  bucket's minimum and maximum, and **every** point beyond a tolerance, so a reduction can
  never hide a violation (STYLE §10).
* :func:`prognosis` fits a straight line to the recent flights of the current trend segment
  (ordinary least squares on flight hours) and extrapolates it to the next tolerance:
  "≈ N flight hours to limit" with a 95 % interval from the slope's interval, or "no trend"
  when the slope is not significantly positive.
* :func:`sparkline` gives the points of a small SVG polyline (the fleet page's glyph).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy import stats

__all__ = [
    "Prognosis",
    "downsample",
    "format_hours",
    "prognosis",
    "segment_start",
    "sparkline",
]


def downsample(
    y: Sequence[float | None],
    *,
    max_points: int,
    lo: float | None = None,
    hi: float | None = None,
) -> list[int]:
    """Indices of the points to draw: bucket min and max, ends, and every point beyond a limit.

    Parameters
    ----------
    y : sequence of float or None
        The series in drawing order (None or NaN: no value, never kept for its own sake).
    max_points : int
        Approximate budget of ordinary points (two per bucket); points beyond ``lo``/``hi``
        come on top of it, all of them.
    lo, hi : float, optional
        The tolerance band; a point with ``y < lo`` or ``y > hi`` is always kept.

    Returns
    -------
    list of int
        Sorted, unique indices into ``y``.
    """
    if max_points < 2:
        raise ValueError(f"max_points must be >= 2, got {max_points}")
    n = len(y)
    if n <= max_points:
        return list(range(n))
    v = np.array([np.nan if x is None else float(x) for x in y], dtype=float)
    keep = {0, n - 1}
    fin = np.isfinite(v)
    beyond = np.zeros(n, dtype=bool)
    if hi is not None:
        beyond |= fin & (v > hi)
    if lo is not None:
        beyond |= fin & (v < lo)
    keep.update(np.flatnonzero(beyond).tolist())
    n_buckets = max(1, max_points // 2)
    edges = np.linspace(0, n, n_buckets + 1).astype(int)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        seg = v[a:b]
        ok = np.isfinite(seg)
        if not ok.any():
            continue
        keep.add(a + int(np.argmax(np.where(ok, seg, -np.inf))))
        keep.add(a + int(np.argmin(np.where(ok, seg, np.inf))))
    return sorted(keep)


def segment_start(hours: Sequence[float], breaks: Sequence[float]) -> int:
    """Index of the first point of the current trend segment.

    ``breaks`` are the flight-hour positions of sensor replacements; the segment starts at
    the first point at or after the latest break (0 without breaks).
    """
    if not breaks or not hours:
        return 0
    last = max(breaks)
    for i, h in enumerate(hours):
        if h >= last:
            return i
    return len(hours)


class Prognosis(NamedTuple):
    """Outcome of :func:`prognosis`.

    ``status`` is ``to_limit`` (a significant rising trend; ``hours`` to reach ``limit``
    with the 95 % interval ``[hours_lo, hours_hi]``, ``hours_hi`` may be ``inf``),
    ``beyond`` (the latest value is already past ``limit``), ``no_trend`` or ``too_few``.
    """

    status: str
    hours: float | None
    hours_lo: float | None
    hours_hi: float | None
    slope: float | None  #: per flight hour
    slope_se: float | None
    n: int
    limit: float | None
    limit_name: str | None


def prognosis(
    hours: Sequence[float],
    values: Sequence[float | None],
    limits: Sequence[tuple[str, float]],
    *,
    window: int = 8,
    min_points: int = 4,
    level: float = 0.95,
) -> Prognosis:
    """Fit ``values`` against ``hours`` over the last ``window`` points and extrapolate.

    Parameters
    ----------
    hours : sequence of float
        Flight hours at each point (cumulative, increasing), of the current segment only.
    values : sequence of float or None
        The statistic (None: no value, skipped).
    limits : sequence of (name, value)
        Tolerances in increasing order (e.g. ``[("degraded", 9.8), ("failed", 13.0)]``); the
        prognosis aims at the first one above the fitted current value.
    window, min_points : int
        Points used for the fit, and the fewest that make a trend.
    level : float
        Two-sided confidence level of the slope interval behind the hours interval.

    Returns
    -------
    Prognosis
    """
    pts = [
        (float(h), float(v))
        for h, v in zip(hours, values, strict=True)
        if v is not None and math.isfinite(float(v)) and h is not None
    ][-window:]
    n = len(pts)
    lims = sorted((float(v), name) for name, v in limits if v is not None)
    if not lims:
        return Prognosis("no_trend", None, None, None, None, None, n, None, None)
    if n and pts[-1][1] >= lims[-1][0]:
        return Prognosis("beyond", 0.0, 0.0, 0.0, None, None, n, lims[-1][0], lims[-1][1])
    if n < min_points:
        return Prognosis("too_few", None, None, None, None, None, n, None, None)
    x = np.array([p[0] for p in pts])
    y = np.array([p[1] for p in pts])
    xm = x.mean()
    sxx = float(((x - xm) ** 2).sum())
    if sxx <= 0.0:
        return Prognosis("too_few", None, None, None, None, None, n, None, None)
    slope = float(((x - xm) * (y - y.mean())).sum() / sxx)
    intercept = float(y.mean() - slope * xm)
    resid = y - (intercept + slope * x)
    s2 = float((resid**2).sum() / (n - 2))
    se = math.sqrt(s2 / sxx)
    now = intercept + slope * float(x[-1])
    target = next(((v, name) for v, name in lims if v > now), None)
    if target is None:
        return Prognosis("beyond", 0.0, 0.0, 0.0, slope, se, n, lims[-1][0], lims[-1][1])
    limit, name = target
    t_crit = _t_quantile(0.5 + level / 2.0, n - 2)
    if slope <= 0.0 or (se > 0.0 and slope / se < t_crit):
        return Prognosis("no_trend", None, None, None, slope, se, n, limit, name)
    gap = limit - now
    h = gap / slope
    lo = gap / (slope + t_crit * se)
    hi_slope = slope - t_crit * se
    hi = gap / hi_slope if hi_slope > 0.0 else math.inf
    return Prognosis("to_limit", h, lo, hi, slope, se, n, limit, name)


@lru_cache(maxsize=256)
def _t_quantile(q: float, df: int) -> float:
    """Student-t quantile (cached: a page asks for the same few over and over)."""
    return float(stats.t.ppf(q, df))


def sparkline(values: Sequence[float | None], *, width: float = 80, height: float = 18) -> str:
    """SVG polyline ``points`` of ``values`` scaled into ``width`` x ``height`` (y up).

    Missing values are skipped; a flat or single-point series is drawn at mid-height.
    """
    pts = [(i, float(v)) for i, v in enumerate(values) if v is not None and math.isfinite(v)]
    if not pts:
        return ""
    n = len(values)
    vs = [v for _, v in pts]
    vmin, vmax = min(vs), max(vs)
    span = vmax - vmin
    out = []
    for i, v in pts:
        x = width * (i / (n - 1) if n > 1 else 0.5)
        y = height / 2 if span <= 0 else height - 1 - (height - 2) * (v - vmin) / span
        out.append(f"{x:.1f},{y:.1f}")
    return " ".join(out)


def format_hours(h: float) -> str:
    """Flight hours as a prognosis states them: whole hours from 10 h, one decimal below."""
    return f"{h:.0f}" if h >= 10 else f"{h:.1f}"
