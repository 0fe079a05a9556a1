"""Exact discrete first-order Gauss-Markov records (ALGORITHMS 6.1): the process the
identification assumes, used to simulate its confidence belt and by the Monte-Carlo checks."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter


def simulate_gauss_markov(
    n: int, dt_s: float, tau_s: float, sigma: float = 1.0, *, size: int = 1, rng=None
) -> NDArray[np.float64]:
    """Exact discrete first-order Gauss-Markov records, shape (size, n), stationary start.

    ``x_0 ~ N(0, sigma^2)``, ``x_{k+1} = phi x_k + w_k``, ``phi = exp(-dt/tau)``,
    ``Var w = sigma^2 (1 - phi^2)`` (ALGORITHMS 6.1).
    """
    rng = np.random.default_rng(rng)
    x = _ar1(rng.standard_normal((size, n)), math.exp(-dt_s / tau_s))
    return sigma * np.asarray(x, dtype=np.float64)


def _ar1(e: NDArray[np.floating], phi: float) -> NDArray[np.floating]:
    """Unit-variance stationary AR(1) driven by standard normals e (rows are records)."""
    u = e * e.dtype.type(math.sqrt(1.0 - phi * phi))
    u[..., 0] = e[..., 0]  # x_0 ~ N(0, 1)
    b, a = np.array([1.0], e.dtype), np.array([1.0, -phi], e.dtype)
    return lfilter(b, a, u, axis=-1)  # x_k = phi x_{k-1} + u_k
