"""Stochastic sensor error processes: first-order Gauss-Markov and white increment noise.

Notes
-----
A first-order Gauss-Markov (GM) process ``mu`` with standard deviation ``sigma`` and correlation
time ``tau`` obeys ``mu' = -mu / tau + sigma sqrt(2 / tau) xi(t)``; its autocovariance is
``R(s) = sigma**2 exp(-|s| / tau)``. Sampled every ``dt`` it is exactly the AR(1) sequence

    mu_k = phi mu_{k-1} + w_k,   phi = exp(-dt / tau),   w_k ~ N(0, sigma**2 (1 - phi**2)),

started here from the stationary law ``mu_0 ~ N(0, sigma**2)`` (ALGORITHMS.md section 6.1), so
every sample has variance ``sigma**2`` and the lag-``m`` autocovariance is exactly
``sigma**2 phi**m``. The recursion runs in ``scipy.signal.lfilter`` (no Python loop).

White noise of density ``N`` (units/sqrt(Hz)) integrated over an interval ``dt`` is an
increment with standard deviation ``N sqrt(dt)`` (velocity / angle random walk).

Random draws are taken in a documented order so that slow reference code in the tests can
reproduce them sample for sample: ``xi = rng.standard_normal(shape)`` once per call.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

FloatArray = NDArray[np.float64]

__all__ = ["gauss_markov", "white_increments"]


def gauss_markov(
    n: int,
    dt: float,
    sigma: float,
    tau: float,
    rng: np.random.Generator,
    *,
    tau_from: Sequence[tuple[int, float]] = (),
    size: int | None = None,
) -> FloatArray:
    """Exactly discretised first-order Gauss-Markov samples, started stationary.

    Parameters
    ----------
    n : int
        Number of samples (``n >= 1``).
    dt : float
        Sample spacing [s], > 0.
    sigma : float
        Stationary standard deviation (any unit), >= 0.
    tau : float
        Correlation time [s], > 0.
    rng : numpy.random.Generator
        Source of the draws: ``xi = rng.standard_normal((n,) or (n, size))``, then
        ``mu_0 = sigma xi_0`` and ``mu_k = phi mu_{k-1} + sigma sqrt(1 - phi**2) xi_k``.
    tau_from : sequence of (int, float), optional
        Changes of correlation time: from sample index ``k`` on (the step ``k-1 -> k`` and
        later) the process uses ``tau_k``. Indices must increase; ``sigma`` is kept, so the
        process stays stationary with variance ``sigma**2`` across the change.
    size : int, optional
        Number of independent columns; the result is ``(n, size)`` instead of ``(n,)``.

    Returns
    -------
    ndarray, shape (n,) or (n, size)
        The GM samples.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    n = int(n)
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0, got {dt!r}")
    if not (np.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"sigma must be >= 0, got {sigma!r}")
    changes = [(0, float(tau))] + [(int(k), float(tk)) for k, tk in tau_from]
    for k, tk in changes:
        if not (np.isfinite(tk) and tk > 0):
            raise ValueError(f"correlation time must be > 0, got {tk!r}")
        if not 0 <= k <= n:
            raise ValueError(f"tau_from index {k} outside [0, {n}]")
    if any(b[0] < a[0] for a, b in zip(changes, changes[1:], strict=False)):
        raise ValueError(f"tau_from indices must not decrease, got {list(tau_from)!r}")
    shape = (n,) if size is None else (n, int(size))
    xi = rng.standard_normal(shape)
    out = np.empty(shape)
    bounds = [k for k, _ in changes[1:]] + [n]
    prev = None  # mu_{k0-1} at the start of each segment
    for (k0, tk), k1 in zip(changes, bounds, strict=True):
        if k1 <= k0:
            continue
        phi = np.exp(-dt / tk)  # phi = exp(-dt / tau)
        w = sigma * np.sqrt(-np.expm1(-2.0 * dt / tk)) * xi[k0:k1]  # w ~ N(0, s^2 (1 - phi^2))
        if prev is None:
            w[0] = sigma * xi[0]  # mu_0 ~ N(0, sigma^2): stationary start
            zi = np.zeros((1,) + shape[1:])
        else:
            zi = np.reshape(phi * prev, (1,) + shape[1:])  # lfilter state: phi * mu_{k0-1}
        # mu_k = phi mu_{k-1} + w_k  (transfer function 1 / (1 - phi z^-1))
        seg, _ = lfilter([1.0], [1.0, -phi], w, axis=0, zi=zi)
        out[k0:k1] = seg
        prev = seg[-1]
    return out


def white_increments(
    n: int, dt: float, density: float, rng: np.random.Generator, *, size: int | None = None
) -> FloatArray:
    """Integrated white noise over intervals ``dt``: ``density * sqrt(dt) * xi``.

    Parameters
    ----------
    n : int
        Number of increments.
    dt : float
        Interval [s], > 0.
    density : float
        Noise density (unit/sqrt(Hz), e.g. m/s^2/sqrt(Hz) for an accelerometer), >= 0.
    rng : numpy.random.Generator
        ``xi = rng.standard_normal((n,) or (n, size))``.
    size : int, optional
        Independent columns.

    Returns
    -------
    ndarray, shape (n,) or (n, size)
        Increments in unit*s (m/s for an accelerometer, rad for a gyro).
    """
    if int(n) != n or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0, got {dt!r}")
    if not (np.isfinite(density) and density >= 0):
        raise ValueError(f"noise density must be >= 0, got {density!r}")
    shape = (int(n),) if size is None else (int(n), int(size))
    return density * np.sqrt(dt) * rng.standard_normal(shape)
