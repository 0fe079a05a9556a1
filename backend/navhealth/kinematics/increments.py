"""Sampled IMU rates to increments over ``(t[k-1], t[k]]``.

Notes
-----
An increment IMU reports ``dv_k = int f dt`` and ``dtheta_k = int omega dt`` over
``(t[k-1], t[k]]`` in body axes (the integrals of the body-frame components; coning and
sculling corrections are the strapdown's business, not this conversion's). A rate-form log
holds samples ``f(t_k)``, ``omega(t_k)`` instead; this module integrates them by the
trapezoid rule between samples:

    dv_k = (t_k - t_{k-1}) (f_{k-1} + f_k) / 2,      k >= 1
    dv_0 = f_0 / rate_hz                             (rectangle over (t_0 - 1/rate_hz, t_0])

and likewise for ``dtheta``.

Accuracy: the trapezoid is exact for rates linear in time over each interval. For a smooth
rate with second derivative bounded by M, one increment errs by at most ``M dt^3 / 12`` and a
sum of increments over T seconds by at most ``M T dt^2 / 12`` (e.g. a 1 Hz, 1 rad/s sinusoid
sampled at 100 Hz: 3.3e-6 rad per increment, relative 3.3e-4). The first row, a rectangle,
errs by ``|f'| dt^2 / 2``. White sample noise of standard deviation s becomes increment noise
of standard deviation ``s dt / sqrt(2)`` with lag-one correlation 1/2 (the rule averages
neighbours), so noise densities identified from converted logs read about ``1/sqrt(2)`` low
at the highest frequencies; the low-frequency (bias, random-walk) content is unchanged.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


class Increments(NamedTuple):
    """Velocity and angle increments over ``(t[k-1], t[k]]`` in body axes."""

    dv: FloatArray  #: (N, 3) m/s
    dtheta: FloatArray  #: (N, 3) rad


def rates_to_increments(t: ArrayLike, acc: ArrayLike, gyr: ArrayLike, rate_hz: float) -> Increments:
    """Convert sampled specific force and angular rate to increments (trapezoid rule).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s], strictly increasing.
    acc : array_like, shape (N, 3)
        Specific force samples f(t_k) [m/s^2], body axes.
    gyr : array_like, shape (N, 3)
        Angular rate samples omega(t_k) [rad/s], body axes.
    rate_hz : float
        Nominal sample rate; the first increment covers ``(t_0 - 1/rate_hz, t_0]``.

    Returns
    -------
    Increments
        ``dv`` [m/s] and ``dtheta`` [rad], each (N, 3); see the module notes for accuracy.
    """
    t = np.asarray(t, dtype=np.float64)
    acc = np.asarray(acc, dtype=np.float64)
    gyr = np.asarray(gyr, dtype=np.float64)
    n = t.shape[0] if t.ndim == 1 else -1
    if n < 1 or acc.shape != (n, 3) or gyr.shape != (n, 3):
        raise ValueError(
            f"need t (N,), acc (N, 3), gyr (N, 3) with N >= 1; got {t.shape}, {acc.shape}, "
            f"{gyr.shape}"
        )
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be positive and finite, got {rate_hz!r}")
    dt = np.diff(t)
    if np.any(~(dt > 0)):
        raise ValueError("t must be strictly increasing")

    def integrate(x: FloatArray) -> FloatArray:
        out = np.empty_like(x)
        out[0] = x[0] / rate_hz  # rectangle over the first nominal period
        out[1:] = 0.5 * (x[:-1] + x[1:]) * dt[:, None]  # trapezoid between samples
        return out

    return Increments(integrate(acc), integrate(gyr))
