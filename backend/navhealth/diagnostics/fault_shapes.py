"""A fault's shape and its evidence: change-point fits, raw-output tests, the log corrected.

The pieces of :mod:`navhealth.diagnostics.hypotheses` that need no filter run: the evidence a
stuck output or a noise increase leaves in the raw increments, the least-squares change-point
fits of a step, a ramp or a scale-factor change to a smoothed error estimate, and the flight
with a fitted fault removed from its increments.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from navhealth.flightlog.log import FlightLog

FloatArray = NDArray[np.float64]

#: identical successive increments over this long make an output stuck: under white noise
#: two successive samples are never equal, and a quantized real sensor in flight does not
#: hold one code for 1000 samples
STUCK_MIN_S = 10.0
#: a noise increase: the noise level after the change point over before exceeds this factor
#: (see :func:`noise_change`)
NOISE_FACTOR = 1.5
#: window of the noise level [s]
NOISE_WINDOW_S = 10.0
#: least tail of the flight after an onset for a change-point fit [s]
MIN_TAIL_S = 30.0
#: the shapes fitted to the smoothed error estimate (they compete by the fit's residual)
CHANGE_KINDS = ("step", "ramp", "scale")


def axis_increments(log: FlightLog, sensor: str) -> FloatArray:
    kind, axis = sensor.split("_")
    data = log.imu.dv if kind == "accel" else log.imu.dtheta
    return np.asarray(data[:, "xyz".index(axis)], dtype=float)


def stuck_onset(log: FlightLog, sensor: str) -> float | None:
    """Start of the first run of identical increments lasting :data:`STUCK_MIN_S`, or None."""
    y = axis_increments(log, sensor)
    t = log.imu.t
    if len(y) < 3:
        return None
    same = np.concatenate([[False], np.diff(y) == 0.0])
    # runs of consecutive repeats: a run of repeats starting at sample i freezes y[i - 1]
    edges = np.diff(np.concatenate([[0], same.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    for a, b in zip(starts, ends, strict=True):
        if t[b - 1] - t[a - 1] >= STUCK_MIN_S:
            return float(t[a - 1])
    return None


def noise_change(log: FlightLog, sensor: str) -> tuple[float, float] | None:
    """Change point and factor of the raw output's noise level: (t0, after / before).

    The second difference of white increments has sigma sqrt(6) N sqrt(dt), and the motion
    contributes little to it at the IMU rate. Its level per :data:`NOISE_WINDOW_S` window is
    a median absolute value (robust to the motion's bursts); the change point splits the log
    levels into two means with the least residual. None when the flight is too short.
    """
    y = axis_increments(log, sensor)
    t = log.imu.t[1:-1]
    d2 = np.abs(y[2:] - 2.0 * y[1:-1] + y[:-2])
    dt = float(np.median(np.diff(log.imu.t)))
    per = max(1, int(round(NOISE_WINDOW_S / dt)))
    nw = len(d2) // per
    if nw < 6:
        return None
    med = np.median(d2[: nw * per].reshape(nw, per), axis=1)
    if not np.all(med > 0):
        return None
    z = np.log(med)
    c = np.cumsum(z)
    k = np.arange(2, nw - 1)  # at least two windows on each side
    m_lo, m_hi = c[k - 1] / k, (c[-1] - c[k - 1]) / (nw - k)
    gain = k * (nw - k) / nw * (m_hi - m_lo) ** 2  # between-segment sum of squares
    j = int(np.argmax(gain))
    return float(t[k[j] * per]), float(math.exp(m_hi[j] - m_lo[j]))


def change_curves(t: FloatArray, y: FloatArray, kind: str) -> tuple[FloatArray, FloatArray]:
    """Magnitude and residual sum of squares of the fit with the onset at each ``t``.

    y = 0 before t0, then b (step) or r (t - t0) (ramp); closed form per t0 from suffix sums,
    O(E). ``t`` and ``y`` finite.
    """

    def suffix(a: FloatArray) -> FloatArray:
        return np.cumsum(a[::-1])[::-1]

    n = suffix(np.ones_like(t))
    s1 = suffix(y)
    total = float(np.sum(y * y))
    if kind == "step":
        mag = s1 / n
        return mag, total - s1 * mag
    if kind == "ramp":
        st, st2, sty = suffix(t), suffix(t * t), suffix(t * y)
        num = sty - t * s1
        den = st2 - 2.0 * t * st + n * t * t
        with np.errstate(divide="ignore", invalid="ignore"):
            mag = np.where(den > 0, num / den, 0.0)
        return mag, total - mag * num
    raise ValueError(f"a change is fitted as a step or a ramp, not {kind!r}")


def fit_change(
    t: FloatArray, y: FloatArray, kind: str, *, onset_s: float | None = None
) -> tuple[float, float, float]:
    """Least-squares change point: y = 0 before t0, then b (step) or r (t - t0) (ramp).

    Every epoch is tried as t0 (:func:`change_curves`), unless ``onset_s`` fixes it; an onset
    leaves at least :data:`MIN_TAIL_S` of flight. Returns (t0, magnitude, residual sum of
    squares).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    mag, sse = change_curves(t, y, kind)
    if onset_s is not None:
        j = min(int(np.searchsorted(t, onset_s)), len(t) - 1)
        return float(t[j]), float(mag[j]), float(sse[j])
    valid = t <= t[-1] - MIN_TAIL_S
    if not valid.any():
        valid[:] = True
    j = int(np.argmin(np.where(valid, sse, np.inf)))
    return float(t[j]), float(mag[j]), float(sse[j])


def output_rate(log: FlightLog, sensor: str, t: FloatArray, span_s: float) -> FloatArray:
    """The axis' measured output averaged over ``(t - span_s, t]`` (m/s^2 or rad/s).

    The regressor of a scale change at the filter epochs ``t`` (``span_s`` the filter
    interval): the increments' running sum interpolated at the interval ends, so an increment
    straddling an end counts in proportion.
    """
    y = axis_increments(log, sensor)
    ti = np.asarray(log.imu.t, dtype=float)
    dt = float(np.median(np.diff(ti)))
    ends = np.concatenate([[ti[0] - dt], ti])
    cum = np.concatenate([[0.0], np.cumsum(y)])
    t = np.asarray(t, dtype=float)
    return (np.interp(t, ends, cum) - np.interp(t - span_s, ends, cum)) / span_s


def scale_curves(y: FloatArray, x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Coefficient c and residual sum of squares of y = c x after t0 with the onset at each
    sample (0 before); closed form from suffix sums, O(E)."""

    def suffix(a: FloatArray) -> FloatArray:
        return np.cumsum(a[::-1])[::-1]

    sxy, sxx = suffix(x * y), suffix(x * x)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(sxx > 0, sxy / sxx, 0.0)
    return c, float(np.sum(y * y)) - c * sxy


def fit_scale(
    t: FloatArray, y: FloatArray, x: FloatArray, *, onset_s: float | None = None
) -> tuple[float, float, float]:
    """Least-squares scale change: y = 0 before t0, then c x (``x`` the output, c = k/(1+k)).

    Onsets as in :func:`fit_change`. Returns (t0, k, residual sum of squares), k the change of
    the scale factor (the output is (1 + k) times the signal).
    """
    t, y, x = (np.asarray(a, dtype=float) for a in (t, y, x))
    ok = np.isfinite(y) & np.isfinite(x)
    t, y, x = t[ok], y[ok], x[ok]
    c, sse = scale_curves(y, x)
    if onset_s is not None:
        j = min(int(np.searchsorted(t, onset_s)), len(t) - 1)
    else:
        valid = t <= t[-1] - MIN_TAIL_S
        if not valid.any():
            valid[:] = True
        j = int(np.argmin(np.where(valid, sse, np.inf)))
    cj = float(c[j])
    return float(t[j]), cj / (1.0 - cj), float(sse[j])


def fit_kind(
    t: FloatArray,
    y: FloatArray,
    kind: str,
    x: FloatArray | None = None,
    *,
    onset_s: float | None = None,
) -> tuple[float, float, float]:
    """:func:`fit_change` for a step or ramp, :func:`fit_scale` (regressor ``x``) for a scale."""
    if kind == "scale":
        if x is None:
            raise ValueError("a scale change is fitted against the output: x is needed")
        return fit_scale(t, y, x, onset_s=onset_s)
    return fit_change(t, y, kind, onset_s=onset_s)


def fault_profile(
    t: FloatArray, kind: str, onset_s: float, magnitude: float, x: FloatArray | None = None
) -> FloatArray:
    """A step, ramp or scale (output ``x``, k = ``magnitude``) error at times ``t``."""
    after = t >= onset_s
    if kind == "step":
        return np.where(after, magnitude, 0.0)
    if kind == "scale":
        if x is None:
            raise ValueError("a scale change's error is the output's: x is needed")
        return np.where(after, magnitude / (1.0 + magnitude) * x, 0.0)
    return np.where(after, magnitude * (t - onset_s), 0.0)


def fault_signal_integral(
    t: FloatArray, dt: float, kind: str, onset_s: float, magnitude: float
) -> FloatArray:
    """Integral of a step or ramp error over each increment's interval (t - dt, t]."""
    a = np.maximum(t - dt, onset_s)
    span = np.clip(t - a, 0.0, None)
    if kind == "step":
        return magnitude * span
    if kind == "ramp":
        return 0.5 * magnitude * np.where(span > 0, (t - onset_s) ** 2 - (a - onset_s) ** 2, 0.0)
    raise ValueError(f"only a step or a ramp can be removed from the output, not {kind!r}")


def correct_log(
    log: FlightLog, sensor: str, kind: str, onset_s: float, magnitude: float
) -> FlightLog:
    """The flight with a step, ramp or scale error of one axis removed from its increments.

    A scale change k divides the increments whose mid-interval time is at or after the onset
    by 1 + k (the simulator's ``scale`` fault acts on the same increments).
    """
    t = np.asarray(log.imu.t, dtype=float)
    dt = float(np.median(np.diff(t)))
    kind_s, axis = sensor.split("_")
    field = "dv" if kind_s == "accel" else "dtheta"
    data = np.array(getattr(log.imu, field), dtype=float, copy=True)
    col = "xyz".index(axis)
    if kind == "scale":
        data[t - 0.5 * dt >= onset_s, col] /= 1.0 + magnitude
    else:
        data[:, col] -= fault_signal_integral(t, dt, kind, onset_s, magnitude)
    return replace(log, imu=replace(log.imu, **{field: data}))
