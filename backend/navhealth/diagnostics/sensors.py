"""Backward, per-sensor statistics: beta_S and the windowed F_S from smoother residuals.

For sensor state k, ``beta_S = d_k^2 / Delta P_kk`` over testable epochs (ALGORITHMS 3.4).
Smoother residuals are strongly autocorrelated (tens to hundreds of seconds), so F_S is a mean
over a *time* window (default 120 s) evaluated on a coarse grid, and its flight maximum is
compared with thresholds calibrated by Monte Carlo on the healthy model
(:mod:`navhealth.diagnostics.calibration`), not with the forward eta^2_N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: default F_S window and evaluation step [s]
WINDOW_S = 120.0
STEP_S = 1.0
#: a window needs this fraction of testable samples to be evaluated
MIN_TESTABLE = 0.5


@dataclass
class SensorSeries:
    """beta_S and F_S of one sensor state over a flight."""

    t: FloatArray  #: (E,) epoch times
    beta_s: FloatArray  #: (E,) NaN where not testable
    t_grid: FloatArray  #: (G,) end times of the F_S windows
    F_s: FloatArray  #: (G,) windowed mean of beta_S, NaN where too few testable samples
    testable_fraction: float

    @property
    def beta_s_max(self) -> float | None:
        """Largest beta_S over the flight (None when never testable)."""
        fin = np.isfinite(self.beta_s)
        return float(self.beta_s[fin].max()) if fin.any() else None

    @property
    def F_s_max(self) -> float | None:
        """Largest F_S over the flight (None when no window could be evaluated)."""
        fin = np.isfinite(self.F_s)
        return float(self.F_s[fin].max()) if fin.any() else None


def windowed_mean(
    t: FloatArray,
    x: FloatArray,
    *,
    window_s: float = WINDOW_S,
    step_s: float = STEP_S,
    min_fraction: float = MIN_TESTABLE,
) -> tuple[FloatArray, FloatArray]:
    """Trailing time-window means of ``x`` (NaN = missing) on a grid of step ``step_s``.

    Returns the grid (window end times) and the means; a window with fewer than
    ``min_fraction`` of its samples finite is NaN. O(E) with cumulative sums.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if len(t) == 0 or t[-1] - t[0] < window_s:
        return np.zeros(0), np.zeros(0)
    ok = np.isfinite(x)
    cs = np.concatenate([[0.0], np.cumsum(np.where(ok, x, 0.0))])
    cn = np.concatenate([[0], np.cumsum(ok)])
    grid = np.arange(t[0] + window_s, t[-1] + 1e-9, step_s)
    hi = np.searchsorted(t, grid, side="right")
    lo = np.searchsorted(t, grid - window_s, side="right")
    count = cn[hi] - cn[lo]
    total = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (cs[hi] - cs[lo]) / count
    mean[(count == 0) | (count < min_fraction * total)] = np.nan
    return grid, mean


def sensor_series(
    t: FloatArray,
    beta_s: FloatArray,
    *,
    window_s: float = WINDOW_S,
    step_s: float = STEP_S,
) -> SensorSeries:
    """beta_S and F_S of one sensor state (``beta_s`` NaN where not testable)."""
    beta_s = np.asarray(beta_s, dtype=float)
    grid, F = windowed_mean(t, beta_s, window_s=window_s, step_s=step_s)
    return SensorSeries(
        t=np.asarray(t, dtype=float),
        beta_s=beta_s,
        t_grid=grid,
        F_s=F,
        testable_fraction=float(np.mean(np.isfinite(beta_s))) if len(beta_s) else 0.0,
    )


def onset_time(series: SensorSeries, t_cross: float, *, allowance: float) -> float:
    """Refine a threshold crossing back to where the rise began (CUSUM change point).

    The change point is the last minimum, before the crossing, of the cumulative sum of
    ``beta_S - allowance`` (testable samples only; a one-sided CUSUM for an increase in mean,
    ``allowance`` halfway between the healthy mean 1 and the level crossed). The search spans
    two windows before the crossing.
    """
    t, b = series.t, series.beta_s
    sel = np.isfinite(b) & (t <= t_cross) & (t >= t_cross - 2.0 * WINDOW_S)
    if not sel.any():
        return t_cross
    c = np.cumsum(b[sel] - allowance)
    c = np.concatenate([[0.0], c])
    i = int(len(c) - 1 - np.argmin(c[::-1]))  # last minimum
    ts = t[sel]
    return float(ts[min(i, len(ts) - 1)])


def correction_cusum(
    t: ArrayLike,
    x: ArrayLike,
    var: ArrayLike,
    *,
    allowance: float = 0.5,
    limit: float = 15.0,
    skip_s: float = 60.0,
) -> list[tuple[float, float]]:
    """Change points of the forward filter's corrections to one sensor state (causal).

    Under H0 the correction ``x_{i|i}`` of a state is zero-mean with variance
    ``P_{i|i-1} - P_{i|i}``, independent between epochs. A step in the sensor's error makes
    the normalised corrections one-signed from its onset on; a two-sided CUSUM
    ``g <- max(0, g +- z - allowance)`` alarms when g exceeds ``limit`` (average run length
    under H0 of order e^limit epochs), and the change point is the first epoch of the run that
    led to the alarm (the one after g was last zero).
    The first ``skip_s`` seconds (initial convergence) are skipped. Returns (onset, alarm)
    times, one pair per alarm and sign, the CUSUM restarting after each alarm.
    """
    t = np.asarray(t, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.asarray(x, dtype=float) / np.sqrt(np.asarray(var, dtype=float))
    z[~np.isfinite(z)] = 0.0
    out: list[tuple[float, float]] = []
    start = int(np.searchsorted(t, t[0] + skip_s)) if len(t) else 0
    for sign in (1.0, -1.0):
        g, last0 = 0.0, start
        for i in range(start, len(z)):
            g = max(0.0, g + sign * z[i] - allowance)
            if g == 0.0:
                last0 = i
            elif g > limit:
                out.append((float(t[min(last0 + 1, i)]), float(t[i])))
                g, last0 = 0.0, i
    return sorted(out)
