"""Backward, per-sensor statistics: beta_S and the windowed F_S from smoother residuals.

For sensor state k, ``beta_S = d_k^2 / Delta P_kk`` over testable epochs (ALGORITHMS 3.4).
Smoother residuals are strongly autocorrelated (tens to hundreds of seconds), so F_S is a mean
over a *time* window (default 120 s) evaluated on a coarse grid, and its flight maximum is
compared with thresholds calibrated by Monte Carlo on the healthy model
(:mod:`navhealth.diagnostics.calibration`), not with the forward eta^2_N.

The causal per-sensor tests on the forward filter that date a violation the backward
statistics found are here too: the CUSUM of a state's corrections (:func:`correction_cusum`)
and its running estimate leaving the prior envelope (:func:`estimate_envelope`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq
from scipy.special import ndtr  # not scipy.stats: its import costs ~1 s per CLI run

FloatArray = NDArray[np.float64]
_SQRT_2PI = math.sqrt(2.0 * math.pi)

#: default F_S window and evaluation step [s]
WINDOW_S = 120.0
STEP_S = 1.0
#: a window needs this fraction of testable samples to be evaluated
MIN_TESTABLE = 0.5
#: false-alarm budget of the estimate-envelope test per sensor and flight-hour: the ``failed``
#: budget of ALGORITHMS 7 (the test only dates sensors already out of tolerance)
ENVELOPE_BUDGET = 1e-3
#: the change point is where the excursion that ended in an alarm left this envelope of the
#: signed normalised estimate (inside it 87 % of the time under H0). The 1-sigma envelope let
#: noise excursions that ran into a gyro step date it up to 76 s early (sensitivity study);
#: this one dates it late, by the tens of seconds the step takes to lift the estimate out.
ENVELOPE_INNER = 1.5
#: floor of the normalising variance, as a fraction of the prior variance
ENVELOPE_FLOOR = 1e-2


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
    def beta_s_mean(self) -> float | None:
        """Mean beta_S over the testable epochs: 1 under a correct model (chi^2(1)); None when
        never testable. What a model change moved toward nominal or not (issue 15.4)."""
        fin = np.isfinite(self.beta_s)
        return float(self.beta_s[fin].mean()) if fin.any() else None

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
    onset = np.empty(len(z), dtype=np.int64)
    alarm = np.empty(len(z), dtype=np.int64)
    for sign in (1.0, -1.0):
        m = _cusum_alarms(z, start, sign, float(allowance), float(limit), onset, alarm)
        out += [(float(t[onset[k]]), float(t[alarm[k]])) for k in range(m)]
    return sorted(out)


@numba.njit(cache=True)
def _cusum_alarms(z, start, sign, allowance, limit, onset, alarm):
    """One-sided CUSUM ``g <- max(0, g + sign z - allowance)`` of :func:`correction_cusum`.

    Writes the epoch of each alarm and of its change point (the epoch after g was last zero)
    into alarm[:m] and onset[:m]; returns m.
    """
    g = 0.0
    last0 = start
    m = 0
    for i in range(start, z.shape[0]):
        v = g + sign * z[i] - allowance
        g = v if v > 0.0 else 0.0
        if g == 0.0:
            last0 = i
        elif g > limit:
            onset[m] = min(last0 + 1, i)
            alarm[m] = i
            m += 1
            g = 0.0
            last0 = i
    return m


class EnvelopeTest(NamedTuple):
    """Result of :func:`estimate_envelope` on one sensor state."""

    threshold: float  #: k, the bound on |z| for the flight's false-alarm budget
    events: list[tuple[float, float]]  #: (change point, alarm) times, in time order


def envelope_threshold(theta: float, hours: float, budget: float = ENVELOPE_BUDGET) -> float:
    """Level k such that a unit Ornstein-Uhlenbeck path of ``theta`` correlation times stays
    inside +-k with probability ``(1 - budget) ** hours``.

    Uses Pickands' asymptotic law of the maximum of a Gauss-Markov process,
    ``P(max |z| > k) ~ 2 (Psi(k) + theta k phi(k))`` (Psi the normal tail, phi its density),
    which counts the path's start plus ``theta k^2`` effectively independent samples, k^2 per
    correlation time. It is the continuous-time law, so for a process sampled at the filter's
    epochs it errs on the safe side (checked in tests/diagnostics).
    """
    p = 1.0 - (1.0 - budget) ** max(hours, 1e-6)

    def excess(k: float) -> float:
        return 2.0 * (ndtr(-k) + theta * k * math.exp(-0.5 * k * k) / _SQRT_2PI) - p

    return float(brentq(excess, 0.5, 40.0))


def estimate_envelope(
    t: ArrayLike,
    est: ArrayLike,
    P: ArrayLike,
    *,
    sigma: float,
    tau_s: float,
    budget: float = ENVELOPE_BUDGET,
    inner: float = ENVELOPE_INNER,
    floor: float = ENVELOPE_FLOOR,
    skip_s: float = 60.0,
) -> EnvelopeTest:
    """Causal test of the forward filter's running estimate of a Gauss-Markov sensor error.

    Under H0, with the filter's model right, the estimate ``est = E[b | data so far]`` of a
    bias of prior variance ``sigma^2`` has variance ``v = sigma^2 - P`` (``P`` the posterior
    variance), and since each estimate is a function of the data the next one conditions on,
    ``cov(est(t + s), est(t)) = exp(-s / tau) v(t)``. So ``z = est / sqrt(v)`` is a unit
    Gauss-Markov process: an Ornstein-Uhlenbeck path in the intrinsic time
    ``theta = sum(-ln r_i)``, ``r_i = exp(-dt_i / tau) sqrt(v_{i-1} / v_i)``, which is about
    ``duration / tau`` once ``P`` settles. Its flight maximum has a known law
    (:func:`envelope_threshold`), which gives the alarm level ``k`` for ``budget`` per
    flight-hour without Monte Carlo.

    A fault the filter only slowly observes (a gyro bias step seen through attitude and then
    velocity) drives the estimate away from zero for minutes while each correction stays
    within noise, so the CUSUM of the corrections (:func:`correction_cusum`) may never alarm;
    the estimate accumulates that evidence. ``|z| > k`` is an alarm; its change point is the
    first epoch of the excursion that led to it, after ``sign(z) z`` last sat inside
    ``inner``. The test re-arms once ``sign(z) z`` is back inside ``inner``.

    Parameters
    ----------
    t, est, P : array_like
        Epoch times [s], the running estimate after feedback and its posterior variance.
    sigma, tau_s : float
        The model's stationary standard deviation (with any turn-on part) and correlation
        time of the state.
    budget : float
        False-alarm probability per flight-hour.
    inner : float
        Inner envelope that dates the change point and re-arms the test.
    floor : float
        ``v`` is floored at ``floor sigma^2`` (a state barely observed yet, or a prior inflated
        past ``sigma^2``): that only shrinks ``|z|``.
    skip_s : float
        Initial convergence skipped, as for :func:`correction_cusum`.

    Returns
    -------
    EnvelopeTest
        The level k and the (change point, alarm) pairs.
    """
    t = np.asarray(t, dtype=float)
    start = int(np.searchsorted(t, t[0] + skip_s)) if len(t) else 0
    t = t[start:]
    if len(t) < 2:
        return EnvelopeTest(math.inf, [])
    sig2 = sigma**2
    v = np.maximum(sig2 - np.asarray(P, dtype=float)[start:], floor * sig2)
    z = np.asarray(est, dtype=float)[start:] / np.sqrt(v)
    z[~np.isfinite(z)] = 0.0
    # r <= 1 exactly under the model (v_i >= v_{i-1} exp(-2 dt / tau)); clip rounding
    r = np.exp(-np.diff(t) / tau_s) * np.sqrt(v[:-1] / v[1:])
    theta = float(-np.sum(np.log(np.clip(r, 1e-300, 1.0))))
    k = envelope_threshold(theta, (t[-1] - t[0]) / 3600.0, budget)
    events: list[tuple[float, float]] = []
    for sign in (1.0, -1.0):
        sz = sign * z
        out = np.flatnonzero(sz > k)
        back = np.flatnonzero(sz <= inner)
        pos = 0
        while True:
            nxt = out[np.searchsorted(out, pos) :]
            if not nxt.size:
                break
            i = int(nxt[0])
            before = back[np.searchsorted(back, pos) : np.searchsorted(back, i)]
            j = int(before[-1]) + 1 if before.size else pos
            events.append((float(t[j]), float(t[i])))
            after = back[np.searchsorted(back, i) :]
            if not after.size:
                break
            pos = int(after[0])
    return EnvelopeTest(k, sorted(events, key=lambda e: e[1]))
