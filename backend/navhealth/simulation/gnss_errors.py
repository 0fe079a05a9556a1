"""Time-correlated GNSS errors: first-order Gauss-Markov position/velocity errors, multipath jumps.

The filter models GNSS errors as white with the receiver's sigmas. Real ones are not:
multipath, ionosphere and troposphere residuals wander with correlation times of tens of
seconds to minutes. :class:`GnssCorrelated` adds, on top of the white noise, per NED axis:

* a position error ``p`` and a velocity error ``u``, each a first-order Gauss-Markov process
  (``R(s) = sigma^2 exp(-|s| / tau)``) sampled exactly at the fixes' times of validity
  (:func:`gauss_markov_at`: ``phi_j = exp(-(t_j - t_{j-1}) / tau)``, stationary start), so
  jittered and asynchronous fixes keep the exact law;
* optional multipath jumps (:func:`multipath_jumps`): Poisson arrivals at ``jump_rate_per_h``
  over the flight, each a constant offset ``~ N(0, jump_sigma_m)`` per axis held for an
  exponentially distributed time of mean ``jump_mean_s`` (overlapping jumps add), position
  only.

Default velocity error when only the position's ``sigma:tau`` is given:
``sigma_v = sigma_p / tau``, ``tau_v = tau`` (the rate scale of the position error).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "GnssCorrelated",
    "correlated_errors",
    "gauss_markov_at",
    "multipath_jumps",
    "parse_gnss_correlated",
    "parse_gnss_multipath",
]

_BLOCK_DECAY = 200.0  # largest (t_end - t_start) / tau of one vectorised block


@dataclass(frozen=True)
class GnssCorrelated:
    """Time-correlated GNSS error settings (module notes); metres, m/s, seconds, NED axes."""

    pos_sigma_m: tuple[float, float, float]
    pos_tau_s: float
    vel_sigma_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vel_tau_s: float = 1.0
    jump_rate_per_h: float = 0.0
    jump_sigma_m: float = 0.0
    jump_mean_s: float = 30.0

    def __post_init__(self) -> None:
        for name in ("pos_sigma_m", "vel_sigma_mps"):
            v = getattr(self, name)
            if len(v) != 3 or not all(np.isfinite(x) and x >= 0 for x in v):
                raise ValueError(f"{name} must be 3 finite numbers >= 0, got {v!r}")
        for name in ("pos_tau_s", "vel_tau_s", "jump_mean_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0 [s], got {v!r}")
        for name in ("jump_rate_per_h", "jump_sigma_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")

    @classmethod
    def from_position(cls, sigma_m: float | tuple[float, ...], tau_s: float) -> GnssCorrelated:
        """Position ``sigma`` (one number for every axis, or N, E, D) and ``tau``; velocity
        ``sigma / tau`` with the same ``tau``."""
        s = _triple(sigma_m, "sigma")
        if not (np.isfinite(tau_s) and tau_s > 0):
            raise ValueError(f"the correlation time must be > 0 [s], got {tau_s!r}")
        t = float(tau_s)
        return cls(s, t, (s[0] / t, s[1] / t, s[2] / t), t)


def _triple(x: float | tuple[float, ...], what: str) -> tuple[float, float, float]:
    v = (float(x),) * 3 if isinstance(x, (int, float)) else tuple(float(a) for a in x)
    if len(v) != 3:
        raise ValueError(f"{what} must be one number or N,E,D; got {x!r}")
    return (v[0], v[1], v[2])


def _numbers(text: str, what: str) -> tuple[float, ...]:
    try:
        return tuple(float(a) for a in text.split(","))
    except ValueError:
        raise ValueError(f"{what}: not a number in {text!r}") from None


def parse_gnss_correlated(text: str) -> GnssCorrelated:
    """Parse ``SIGMA_M:TAU_S[:SIGMA_MPS[:TAU_V_S]]`` (each sigma one number or ``N,E,D``).

    Raises
    ------
    ValueError
        Naming the part that is wrong.
    """
    parts = text.split(":")
    if not 2 <= len(parts) <= 4:
        raise ValueError(
            f"--gnss-correlated must be SIGMA_M:TAU_S[:SIGMA_MPS[:TAU_V_S]], got {text!r}"
        )
    sp = _triple(_numbers(parts[0], "SIGMA_M") if "," in parts[0] else float(parts[0]), "SIGMA_M")
    tau = _numbers(parts[1], "TAU_S")[0]
    base = GnssCorrelated.from_position(sp, tau)
    if len(parts) == 2:
        return base
    sv_raw = _numbers(parts[2], "SIGMA_MPS")
    sv = _triple(sv_raw if len(sv_raw) == 3 else sv_raw[0], "SIGMA_MPS")
    tv = _numbers(parts[3], "TAU_V_S")[0] if len(parts) == 4 else tau
    return GnssCorrelated(sp, tau, sv, tv)


def parse_gnss_multipath(text: str, base: GnssCorrelated | None) -> GnssCorrelated:
    """Add ``RATE_PER_H:SIGMA_M[:MEAN_S]`` multipath jumps to ``base`` (or to nothing else)."""
    parts = text.split(":")
    if not 2 <= len(parts) <= 3:
        raise ValueError(f"--gnss-multipath must be RATE_PER_H:SIGMA_M[:MEAN_S], got {text!r}")
    vals = [_numbers(p, "--gnss-multipath")[0] for p in parts]
    b = base or GnssCorrelated((0.0, 0.0, 0.0), 1.0)
    return GnssCorrelated(
        b.pos_sigma_m,
        b.pos_tau_s,
        b.vel_sigma_mps,
        b.vel_tau_s,
        jump_rate_per_h=vals[0],
        jump_sigma_m=vals[1],
        jump_mean_s=vals[2] if len(vals) == 3 else 30.0,
    )


def gauss_markov_at(
    t: FloatArray, sigma: FloatArray, tau: float, rng: np.random.Generator
) -> FloatArray:
    """First-order Gauss-Markov samples at non-decreasing times ``t``, exact and stationary.

    Parameters
    ----------
    t : ndarray, shape (m,)
        Sample times [s].
    sigma : ndarray, shape (k,)
        Stationary standard deviation per column.
    tau : float
        Correlation time [s].
    rng : numpy.random.Generator
        ``xi = rng.standard_normal((m, k))``; ``mu_0 = sigma xi_0``,
        ``mu_j = phi_j mu_{j-1} + sigma sqrt(1 - phi_j^2) xi_j``.

    Returns
    -------
    ndarray, shape (m, k)
    """
    t = np.asarray(t, float)
    sigma = np.asarray(sigma, float)
    m, k = t.size, sigma.size
    xi = rng.standard_normal((m, k))
    out = np.empty((m, k))
    if m == 0:
        return out
    dtj = np.diff(t)
    w = np.empty((m, k))
    w[0] = sigma * xi[0]
    w[1:] = sigma * np.sqrt(-np.expm1(-2.0 * dtj / tau))[:, None] * xi[1:]
    # mu_j = sum_{i <= j} w_i exp(-(t_j - t_i) / tau), block by block so that the scaled
    # partial sums stay finite: inside a block, exp(+-(t - t_start) / tau) <= e^_BLOCK_DECAY
    prev = np.zeros(k)
    start = 0
    while start < m:
        stop = int(np.searchsorted(t, t[start] + _BLOCK_DECAY * tau, "right"))
        stop = max(stop, start + 1)
        s = (t[start:stop] - t[start]) / tau
        acc = np.cumsum(w[start:stop] * np.exp(s)[:, None], axis=0)
        if start:  # mu_{start-1} decayed to t[start]
            acc += prev * np.exp(-(t[start] - t[start - 1]) / tau)
        out[start:stop] = acc * np.exp(-s)[:, None]
        prev = out[stop - 1]
        start = stop
    return out


def multipath_jumps(
    t: FloatArray,
    rate_per_h: float,
    sigma_m: float,
    mean_s: float,
    rng: np.random.Generator,
) -> FloatArray:
    """Sum of held offsets at times ``t`` (module notes), shape (m, 3) [m] NED."""
    t = np.asarray(t, float)
    out = np.zeros((t.size, 3))
    if t.size == 0 or rate_per_h <= 0 or sigma_m <= 0:
        return out
    span = float(t[-1] - t[0])
    n = int(rng.poisson(rate_per_h * span / 3600.0))
    starts = t[0] + span * rng.random(n)
    lengths = rng.exponential(mean_s, n)
    offsets = sigma_m * rng.standard_normal((n, 3))
    for a, L, off in zip(starts, lengths, offsets, strict=True):
        i0, i1 = np.searchsorted(t, [a, a + L])
        out[i0:i1] += off
    return out


def correlated_errors(
    t: FloatArray, spec: GnssCorrelated, streams: tuple[np.random.Generator, ...]
) -> tuple[FloatArray, FloatArray]:
    """Correlated position and velocity errors (m, 3) at the fixes' times ``t``.

    ``streams`` = (position GM, velocity GM, jumps): independent generators.
    """
    rp, rv, rj = streams
    dp = gauss_markov_at(t, np.asarray(spec.pos_sigma_m), spec.pos_tau_s, rp)
    dv = gauss_markov_at(t, np.asarray(spec.vel_sigma_mps), spec.vel_tau_s, rv)
    dp += multipath_jumps(t, spec.jump_rate_per_h, spec.jump_sigma_m, spec.jump_mean_s, rj)
    return dp, dv
