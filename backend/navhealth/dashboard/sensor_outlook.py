"""A sensor's prognosis as the pages and the API give it: F_S and bias, the nearer crossing shown.

Two degradation models per sensor (issue 17.4), fitted over the same points (the current
trend segment, flights another sensor explains left out, each at its flight's end:
:func:`.sensor_trends.segment_points`):

* F_S max against the decision's tolerances (:func:`.sensor_trends.sensor_prognosis`);
* the estimated bias (the report's ``sensors.<s>.bias_mean``, stored as the ``bias_mean``
  metric) against ``±BIAS_LIMIT_SIGMA * bias_sigma`` of the unit's current sensor model (the
  band the aircraft page draws around the bias trend), by
  :func:`navhealth.diagnostics.prognosis.bias_prognosis`.

The sensor's prognosis is the one whose limit comes first (:func:`nearer`): a statistic
already beyond its limit, else the smaller predicted hours to a limit; with neither crossing,
"no trend" when either had points enough for a fit, else "insufficient data" with its reason.
``tests/validation/studies/prognosis.py`` scores :func:`bias_trend_prognosis` itself on
simulated ageing units.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

from navhealth.diagnostics.prognosis import MIN_POINTS, Prognosis, bias_prognosis

from .sensor_trends import point_hours, segment_points, sensor_prognosis

__all__ = [
    "BIAS_LIMIT_NAME",
    "BIAS_LIMIT_SIGMA",
    "Outlook",
    "StatPrognosis",
    "bias_limit",
    "bias_trend_prognosis",
    "nearer",
    "outlook_json",
    "sensor_outlook",
]

#: the bias limit in the model's ``bias_sigma``: the page's band around the bias trend
BIAS_LIMIT_SIGMA = 3.0
#: ``limit_name`` of a bias prognosis (the F_S ones are named by state: degraded, failed)
BIAS_LIMIT_NAME = "bias"
FS, BIAS = "F_S_max", "bias_mean"


class StatPrognosis(NamedTuple):
    """The prognosis of one statistic of a sensor.

    ``reason`` says why a ``too_few`` answer is one: ``no_points`` (no flight in the current
    segment has the statistic), ``few_points`` (fewer than ``MIN_POINTS``), ``no_spread``
    (the points share one flight hour), ``no_limit`` (the sensor model gives no bias limit);
    None otherwise. ``points`` counts the segment's flights (before the fit's window).
    """

    statistic: str
    prognosis: Prognosis
    reason: str | None
    points: int


class Outlook(NamedTuple):
    """A sensor's two prognoses and the one shown (``chosen``, one of ``fs`` and ``bias``)."""

    chosen: StatPrognosis
    fs: StatPrognosis
    bias: StatPrognosis
    bias_limit: float | None


def bias_limit(bias_sigma: float | None) -> float | None:
    """The bias limit of a sensor model's axis (None without a usable ``bias_sigma``)."""
    if bias_sigma is None or not math.isfinite(bias_sigma) or bias_sigma <= 0.0:
        return None
    return BIAS_LIMIT_SIGMA * float(bias_sigma)


def _reason(p: Prognosis) -> str | None:
    if p.status != "too_few":
        return None
    if p.n == 0:
        return "no_points"
    return "few_points" if p.n < MIN_POINTS else "no_spread"


def bias_trend_prognosis(
    bias_points: Sequence[Mapping[str, Any]],
    *,
    breaks: Sequence[float],
    limit: float | None,
    duration_h: Mapping[str, float],
) -> StatPrognosis:
    """The bias prognosis of one sensor over its current trend segment.

    Parameters
    ----------
    bias_points : sequence of mapping
        The sensor's ``bias_mean`` trend points in flight order (``flight``,
        ``flight_hours`` before the flight, ``value``, optional ``relation``).
    breaks : sequence of float
        Flight hours of the unit replacements (the segment starts at the latest).
    limit : float or None
        The symmetric limit ``±limit`` (:func:`bias_limit`); None: ``too_few``, ``no_limit``.
    duration_h : mapping
        Flight id -> its duration in hours (a point stands at its flight's end).

    Returns
    -------
    StatPrognosis
        ``limit_name`` is :data:`BIAS_LIMIT_NAME`; ``limit`` carries the sign of the side
        the trend heads for.
    """
    seg = segment_points(bias_points, breaks=breaks)
    values = [p["value"] for p in seg]
    if limit is None:
        n = sum(v is not None and math.isfinite(v) for v in values)
        p = Prognosis("too_few", None, None, None, None, None, n, None, None)
        return StatPrognosis(BIAS, p, "no_limit", len(seg))
    p = bias_prognosis(point_hours(seg, duration_h), values, limit)
    if p.limit_name is not None:
        p = p._replace(limit_name=BIAS_LIMIT_NAME)
    return StatPrognosis(BIAS, p, _reason(p), len(seg))


def _rank(p: Prognosis) -> tuple[int, float]:
    if p.status == "beyond":
        return (0, 0.0)
    if p.status == "to_limit" and p.hours is not None:
        return (1, p.hours)
    return (2, 0.0) if p.status == "no_trend" else (3, 0.0)


def nearer(fs: StatPrognosis, bias: StatPrognosis) -> StatPrognosis:
    """The prognosis a sensor shows: the earlier crossing (beyond, then fewer hours to a limit),
    else "no trend" before "insufficient data"; a tie goes to F_S (the decision's statistic)."""
    return bias if _rank(bias.prognosis) < _rank(fs.prognosis) else fs


def sensor_outlook(
    fs_points: Sequence[Mapping[str, Any]],
    bias_points: Sequence[Mapping[str, Any]],
    *,
    breaks: Sequence[float],
    limits: Sequence[tuple[str, float]],
    bias_sigma: float | None,
    duration_h: Mapping[str, float],
) -> Outlook:
    """Both prognoses of one sensor and the one it shows (module docstring).

    Parameters
    ----------
    fs_points, bias_points : sequence of mapping
        The sensor's ``F_S_max`` and ``bias_mean`` trend points (see
        :func:`bias_trend_prognosis`).
    breaks : sequence of float
        Flight hours of the unit replacements.
    limits : sequence of (name, value)
        The F_S tolerances (``[("degraded", x), ("failed", y)]``).
    bias_sigma : float or None
        The axis's ``bias_sigma`` in the unit's current sensor model.
    duration_h : mapping
        Flight id -> duration in hours.
    """
    fp, n_fs = sensor_prognosis(fs_points, breaks=breaks, limits=limits, duration_h=duration_h)
    fs = StatPrognosis(FS, fp, _reason(fp), n_fs)
    lim = bias_limit(bias_sigma)
    bias = bias_trend_prognosis(bias_points, breaks=breaks, limit=lim, duration_h=duration_h)
    return Outlook(nearer(fs, bias), fs, bias, lim)


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _stat_json(sp: StatPrognosis) -> dict[str, Any]:
    p = sp.prognosis
    return {
        "statistic": sp.statistic,
        "status": p.status,
        "hours": _finite(p.hours),
        "hours_lo": _finite(p.hours_lo),
        "hours_hi": _finite(p.hours_hi),  # None with status to_limit: no upper bound
        "slope_per_h": _finite(p.slope),
        "slope_se_per_h": _finite(p.slope_se),
        "n": p.n,
        "segment_flights": sp.points,
        "limit": _finite(p.limit),
        "limit_name": p.limit_name,
        "reason": sp.reason,
    }


def outlook_json(o: Outlook) -> dict[str, Any]:
    """The outlook as plain JSON: the shown prognosis (``statistic`` says which) and both."""
    bias = _stat_json(o.bias)
    bias["bias_limit"] = o.bias_limit
    bias["limit_sigma"] = BIAS_LIMIT_SIGMA
    return {**_stat_json(o.chosen), FS: _stat_json(o.fs), BIAS: bias}
