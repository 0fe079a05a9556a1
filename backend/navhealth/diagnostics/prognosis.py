"""Prognosis: a straight-line degradation model over flight hours and when it meets a limit.

A sensor's per-flight statistic (its estimated bias, its F_S) is modelled over the recent
flights of its current segment as ``y = a + b h + e`` with independent Gaussian ``e`` (ordinary
least squares). The prognosis is the flight hour at which the fitted *mean* reaches the next
tolerance, and its interval is the inverse-regression (Fieller) interval: every hour ``h``
at which the line's two-sided ``level`` confidence band contains the limit,

    (L - a - b h)^2 <= t^2 s^2 (1/n + (h - h_mean)^2 / Sxx),

which accounts for the intercept's uncertainty as well as the slope's (an interval from the
slope alone is too narrow when the points scatter about the line). It is bounded exactly when
the slope is significant at ``level`` (``|b| / se(b) > t``); otherwise the answer is
``no_trend``. Fewer than ``min_points`` usable points give ``too_few``: the insufficient-data
flag of the page, not a verdict. ``tests/validation/studies/prognosis.py`` measures the
interval's coverage on simulated ageing units whose crossing hour is known.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.special import stdtrit  # Student-t quantile, without scipy.stats' import cost

__all__ = ["MIN_POINTS", "WINDOW", "Prognosis", "bias_prognosis", "crossing_interval", "prognosis"]

WINDOW = 8  #: default number of latest points a fit uses
MIN_POINTS = 4  #: default fewest usable points that make a trend (fewer: ``too_few``)


class Prognosis(NamedTuple):
    """Outcome of :func:`prognosis`.

    ``status`` is ``to_limit`` (a significant trend towards ``limit``; ``hours`` from the
    latest point to reach it with the ``level`` interval ``[hours_lo, hours_hi]``, which may
    start at 0 or end at ``inf``), ``beyond`` (the latest value is already past ``limit``),
    ``no_trend`` or ``too_few``.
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


@lru_cache(maxsize=256)
def _t_quantile(q: float, df: int) -> float:
    """Student-t quantile (cached: a page asks for the same few over and over)."""
    return float(stdtrit(df, q))


def crossing_interval(
    x: np.ndarray, y: np.ndarray, limit: float, level: float = 0.95
) -> tuple[float, float, float] | None:
    """Point estimate and Fieller interval of the ``x`` where the fitted line reaches ``limit``.

    Parameters
    ----------
    x, y : ndarray
        At least 3 points, ``x`` not all equal.
    limit : float
        The level the mean line is to reach.
    level : float
        Two-sided confidence level.

    Returns
    -------
    (x0, lo, hi) or None
        ``None`` when the slope is not significant at ``level`` (the interval is unbounded);
        otherwise ``lo < hi`` bracket the crossing abscissa ``x0``.
    """
    n = x.size
    xm, ym = float(x.mean()), float(y.mean())
    sxx = float(((x - xm) ** 2).sum())
    b = float(((x - xm) * (y - ym)).sum() / sxx)
    resid = y - (ym + b * (x - xm))
    s2 = float((resid**2).sum() / (n - 2))
    t = _t_quantile(0.5 + level / 2.0, n - 2)
    g = t * t * s2 / sxx  # t^2 var(b)
    quad = b * b - g
    if quad <= 0.0 or b == 0.0:
        return None
    d = limit - ym  # in u = x - xm: (d - b u)^2 = t^2 s^2 / n + g u^2
    disc = b * b * d * d - quad * (d * d - t * t * s2 / n)
    root = math.sqrt(max(disc, 0.0))
    u1, u2 = (b * d - root) / quad, (b * d + root) / quad
    return xm + d / b, xm + min(u1, u2), xm + max(u1, u2)


def prognosis(
    hours: Sequence[float],
    values: Sequence[float | None],
    limits: Sequence[tuple[str, float]],
    *,
    window: int = WINDOW,
    min_points: int = MIN_POINTS,
    level: float = 0.95,
) -> Prognosis:
    """Fit ``values`` against ``hours`` over the last ``window`` points; hours to the next limit.

    Parameters
    ----------
    hours : sequence of float
        Flight hours at each point (cumulative, increasing), of the current segment only.
    values : sequence of float or None
        The statistic (None or non-finite: no value, skipped).
    limits : sequence of (name, value)
        Upper tolerances (e.g. ``[("degraded", 9.8), ("failed", 13.0)]``); the prognosis aims
        at the first one above the fitted current value.
    window, min_points : int
        Points used for the fit, and the fewest that make a trend (at least 3).
    level : float
        Two-sided confidence level of the interval.

    Returns
    -------
    Prognosis
        Hours counted from the latest point.
    """
    pts = [
        (float(h), float(v))
        for h, v in zip(hours, values, strict=True)
        if v is not None and h is not None and math.isfinite(float(v))
    ][-window:]
    n = len(pts)
    lims = sorted((float(v), name) for name, v in limits if v is not None)
    if not lims:
        return Prognosis("no_trend", None, None, None, None, None, n, None, None)
    if n and pts[-1][1] >= lims[-1][0]:
        return Prognosis("beyond", 0.0, 0.0, 0.0, None, None, n, lims[-1][0], lims[-1][1])
    x = np.array([p[0] for p in pts])
    y = np.array([p[1] for p in pts])
    if n < max(min_points, 3) or float(np.ptp(x)) <= 0.0:
        return Prognosis("too_few", None, None, None, None, None, n, None, None)
    xm = float(x.mean())
    sxx = float(((x - xm) ** 2).sum())
    slope = float(((x - xm) * (y - y.mean())).sum() / sxx)
    resid = y - (y.mean() + slope * (x - xm))
    se = math.sqrt(float((resid**2).sum()) / (n - 2) / sxx)
    now = float(y.mean()) + slope * (float(x[-1]) - xm)
    target = next(((v, name) for v, name in lims if v > now), None)
    if target is None:
        return Prognosis("beyond", 0.0, 0.0, 0.0, slope, se, n, lims[-1][0], lims[-1][1])
    limit, name = target
    found = crossing_interval(x, y, limit, level) if slope > 0.0 else None
    if found is None:
        return Prognosis("no_trend", None, None, None, slope, se, n, limit, name)
    x0, lo, hi = found
    last = float(x[-1])
    return Prognosis(
        "to_limit", x0 - last, max(lo - last, 0.0), hi - last, slope, se, n, limit, name
    )


def bias_prognosis(
    hours: Sequence[float],
    values: Sequence[float | None],
    limit: float,
    *,
    window: int = WINDOW,
    min_points: int = MIN_POINTS,
    level: float = 0.95,
) -> Prognosis:
    """:func:`prognosis` of a signed estimate (a bias) against the symmetric limits ``±limit``.

    The direction is the fitted slope's: a bias drifting negative is the prognosis of
    ``-values`` against ``+limit``; the returned ``slope`` and ``limit`` carry the sign back.
    """
    vals = [None if v is None else float(v) for v in values]
    seen = [v for v, h in zip(vals, hours, strict=True) if v is not None and h is not None]
    if seen and math.isfinite(seen[-1]) and seen[-1] <= -limit:  # already past the lower limit
        return Prognosis("beyond", 0.0, 0.0, 0.0, None, None, len(seen[-window:]), -limit,
                         "failed")  # fmt: skip
    up = prognosis(hours, vals, [("failed", limit)], window=window, min_points=min_points,
                   level=level)  # fmt: skip
    if up.slope is None or up.slope >= 0.0 or up.status == "beyond":
        return up
    neg = [None if v is None else -v for v in vals]
    down = prognosis(hours, neg, [("failed", limit)], window=window, min_points=min_points,
                     level=level)  # fmt: skip
    return down._replace(
        slope=None if down.slope is None else -down.slope,
        limit=None if down.limit is None else -down.limit,
    )
