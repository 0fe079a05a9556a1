"""True IMU errors from a different model than the filter's (``--imu-mismatch LEVEL``).

By default the simulator draws the IMU errors from exactly the model the filter assumes
(``true_model``: Gauss-Markov bias, turn-on bias, scale factor, white noise). An
:class:`ImuMismatch` makes the truth depart from that model, per axis ``i`` of each triad::

    y_k = (I + S + M) u_k + G u^a_k + (b + mu'(t) + beta(t)) dt + white

* ``mu'``: the Gauss-Markov bias with ``sigma' = sigma_factor * sigma`` and
  ``tau' = tau_factor * tau`` (the model's sigma, tau);
* ``beta``: a bias random walk from ``beta(0) = 0``, rate-random-walk density
  ``K = rw_per_sqrt_h * sigma / 60`` [unit/s/sqrt(s)], so ``std beta(t) = rw_per_sqrt_h *
  sigma * sqrt(t / 1 h)``;
* ``S``: an extra diagonal scale factor ``~ N(0, scale_factor_ppm * 1e-6)`` per axis, on top of
  the model's own;
* ``M``: axis misalignment and non-orthogonality, the six off-diagonal elements of each
  triad's axis matrix ``~ N(0, misalignment_rad)`` (independent: a general small
  non-orthogonal frame);
* ``G``: gyro g-sensitivity, all nine elements ``~ N(0, g_sensitivity)`` [rad/s per m/s^2],
  driven by the accelerometer's ideal increment ``u^a`` (zero for the accelerometers).

Named levels (:data:`MISMATCH_LEVELS`; ``+g`` adds g-sensitivity of 1 deg/h/g):

=========  =====  =====  ===========  ======  ===========
level      sigma  tau    RW / sqrt h  SF ppm  M urad
=========  =====  =====  ===========  ======  ===========
none       x1     x1     0            0       0
moderate   x1     x0.5   0.5 sigma    20      20
strong     x2     x2     1 sigma      100     100
=========  =====  =====  ===========  ======  ===========

Scale factor and misalignment are absolute (they multiply the motion, not the bias): at the
fast jet's 135 deg/s rolls 20 ppm is 10 deg/h of gyro error for the roll's 5 s, against the
mid-grade model's 0.1 deg/h bias.

Random draws come from their own streams (keys ``(seed, 30 + axis, part)``), so a flight with
and without a mismatch shares every other draw.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["MISMATCH_LEVELS", "ImuMismatch", "mismatch_increments", "parse_imu_mismatch"]

#: 1 deg/h per g in rad/s per m/s^2
DEG_PER_H_PER_G = float(np.deg2rad(1.0) / 3600.0 / 9.80665)
_UNIT = 30  # random-stream unit base: (seed, 30 + axis, part); 36 = cross-axis terms
_RW, _SF = 0, 1


@dataclass(frozen=True)
class ImuMismatch:
    """How the true IMU errors depart from the filter's model (module notes)."""

    name: str = "custom"
    sigma_factor: float = 1.0
    tau_factor: float = 1.0
    rw_per_sqrt_h: float = 0.0
    scale_factor_ppm: float = 0.0
    misalignment_rad: float = 0.0
    g_sensitivity: float = 0.0

    def __post_init__(self) -> None:
        for f in ("sigma_factor", "tau_factor"):
            v = getattr(self, f)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{f} must be > 0, got {v!r}")
        for f in ("rw_per_sqrt_h", "scale_factor_ppm", "misalignment_rad", "g_sensitivity"):
            v = getattr(self, f)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{f} must be >= 0, got {v!r}")

    def rw_density(self, sigma: float) -> float:
        """Rate-random-walk density K [unit/s/sqrt(s)] for a bias of model sigma."""
        return self.rw_per_sqrt_h * sigma / 60.0


#: the named levels of ``--imu-mismatch``
MISMATCH_LEVELS = {
    "none": ImuMismatch("none"),
    "moderate": ImuMismatch("moderate", 1.0, 0.5, 0.5, 20.0, 2e-5),
    "strong": ImuMismatch("strong", 2.0, 2.0, 1.0, 100.0, 1e-4),
}


def parse_imu_mismatch(text: str) -> ImuMismatch:
    """A named level, optionally with ``+g`` (gyro g-sensitivity 1 deg/h/g)."""
    name, _, extra = text.partition("+")
    if name not in MISMATCH_LEVELS or extra not in ("", "g"):
        raise ValueError(
            f"--imu-mismatch must be one of {', '.join(MISMATCH_LEVELS)} with optional +g, "
            f"got {text!r}"
        )
    level = MISMATCH_LEVELS[name]
    return replace(level, name=text, g_sensitivity=DEG_PER_H_PER_G) if extra else level


def _stream(seed: int, unit: int, part: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, unit, part]))


def bias_random_walk(n: int, dt: float, density: float, rng: np.random.Generator) -> FloatArray:
    """Random walk at the IMU epochs from 0: ``beta_k = sum_{j<=k} K sqrt(dt) xi_j``, beta_0 = 0."""
    steps = density * np.sqrt(dt) * rng.standard_normal(n)
    steps[0] = 0.0
    return np.cumsum(steps)


def mismatch_increments(
    ideal: FloatArray, dt: float, sigmas: FloatArray, spec: ImuMismatch, seed: int
) -> FloatArray:
    """The mismatch's extra increments (n, 6) beyond the (rescaled) Gauss-Markov bias.

    Parameters
    ----------
    ideal : ndarray, shape (n, 6)
        Ideal increments ``[dv, dtheta]`` (m/s, rad) of the trajectory.
    dt : float
        IMU interval [s].
    sigmas : ndarray, shape (6,)
        The model's Gauss-Markov bias sigmas per axis (accel x, y, z, gyro x, y, z).
    spec : ImuMismatch
        Mismatch settings.
    seed : int
        Flight seed.

    Returns
    -------
    ndarray, shape (n, 6)
        ``S u + M u + G u^a + beta dt`` per axis.
    """
    n = ideal.shape[0]
    out = np.zeros((n, 6))
    for i in range(6):
        K = spec.rw_density(float(sigmas[i]))
        if K > 0:
            out[:, i] += bias_random_walk(n, dt, K, _stream(seed, _UNIT + i, _RW)) * dt
        if spec.scale_factor_ppm > 0:
            s = spec.scale_factor_ppm * 1e-6 * _stream(seed, _UNIT + i, _SF).standard_normal()
            out[:, i] += s * ideal[:, i]
    cross = _stream(seed, _UNIT + 6, 0)
    if spec.misalignment_rad > 0:
        for a in (0, 3):  # accelerometer triad, gyro triad
            M = spec.misalignment_rad * cross.standard_normal((3, 3))
            np.fill_diagonal(M, 0.0)
            out[:, a : a + 3] += ideal[:, a : a + 3] @ M.T
    if spec.g_sensitivity > 0:
        G = spec.g_sensitivity * _stream(seed, _UNIT + 6, 1).standard_normal((3, 3))
        out[:, 3:] += ideal[:, :3] @ G.T
    return out
