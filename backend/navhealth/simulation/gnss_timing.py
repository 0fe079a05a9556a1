"""GNSS timing and geometry of a simulated flight: fix times, latency, lever arm settings.

Fix ``j`` is valid at ``t_j = phase + j / gnss_hz + e_j`` with ``e_j ~ N(0, jitter)``; it is
stamped ``t_j + latency``. When phase and jitter are zero and ``imu_hz / gnss_hz`` is an
integer the fixes fall on IMU samples and take the trajectory's values exactly (the flights
of earlier versions, bit for bit); otherwise the state is interpolated
(:mod:`navhealth.simulation.sampling`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from navhealth.kinematics.rotations import quat_to_dcm
from navhealth.simulation.sampling import State

_PART_JITTER = 3  # part of the GNSS unit's streams (0, 1, 2: position, velocity, outliers)
#: largest receiver latency accepted [s]
MAX_LATENCY_S = 2.0


class Timing(NamedTuple):
    """Checked GNSS timing and geometry settings (seconds, metres body FRD)."""

    phase: float
    jitter: float
    latency: float
    lever: tuple[float, float, float]


def check_timing(
    gnss_hz: float, phase: float, jitter: float, latency: float, lever: Sequence[float]
) -> Timing:
    """Validate the settings of :func:`~navhealth.simulation.simulate_flight`.

    Raises
    ------
    ValueError
        Naming the setting and its allowed range: phase in ``[0, 1/gnss_hz)``, jitter in
        ``[0, 0.1/gnss_hz]``, latency in ``[0, MAX_LATENCY_S]``, lever arm 3 finite numbers
        within ±100 m.
    """
    period = 1.0 / gnss_hz
    if not (np.isfinite(phase) and 0.0 <= phase < period):
        raise ValueError(f"gnss_phase_s must be in [0, 1/gnss_hz = {period:g}) s, got {phase!r}")
    if not (np.isfinite(jitter) and 0.0 <= jitter <= 0.1 * period):
        raise ValueError(
            f"gnss_jitter_s must be in [0, 0.1/gnss_hz = {0.1 * period:g}] s, got {jitter!r}"
        )
    if not (np.isfinite(latency) and 0.0 <= latency <= MAX_LATENCY_S):
        raise ValueError(f"gnss_latency_s must be in [0, {MAX_LATENCY_S:g}] s, got {latency!r}")
    try:
        arm = tuple(float(x) for x in lever)
    except (TypeError, ValueError):
        raise ValueError(f"lever_arm_m must be 3 numbers, got {lever!r}") from None
    if len(arm) != 3 or not all(np.isfinite(a) and abs(a) <= 100.0 for a in arm):
        raise ValueError(f"lever_arm_m must be 3 finite numbers within ±100 m, got {lever!r}")
    return Timing(float(phase), float(jitter), float(latency), arm)


def fix_times(
    t: np.ndarray, imu_hz: float, gnss_hz: float, timing: Timing, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray | None]:
    """Times of validity of the fixes, and their IMU indices when they fall on samples.

    Parameters
    ----------
    t : ndarray
        IMU sample times [s], uniform from 0.
    imu_hz, gnss_hz : float
        Rates [Hz].
    timing : Timing
        Phase and jitter of the fixes.
    rng : numpy.random.Generator
        Stream of the jitter draws.

    Returns
    -------
    (ndarray, ndarray or None)
        Times of validity within ``[t[0], t[-1]]`` and, on the aligned path, their IMU indices.
    """
    ratio = imu_hz / gnss_hz
    decim = int(round(ratio))
    if timing.phase == 0.0 and timing.jitter == 0.0 and abs(ratio - decim) <= 1e-9 * ratio:
        idx = np.arange(0, len(t), decim)
        return t[idx], idx
    period = 1.0 / gnss_hz
    n = int(np.floor((t[-1] - timing.phase) / period + 1e-9)) + 1
    tv = timing.phase + np.arange(n) * period
    if timing.jitter > 0:
        tv = tv + timing.jitter * rng.standard_normal(n)
    tv = tv[(tv >= t[0]) & (tv <= t[-1])]
    return tv, None


def state_on_samples(traj: Any, idx: np.ndarray) -> State:
    """The trajectory's own state at IMU samples ``idx`` (no interpolation)."""
    return State(
        np.asarray(traj.lat, float)[idx],
        np.asarray(traj.lon, float)[idx],
        np.asarray(traj.h, float)[idx],
        np.asarray(traj.v_n, float)[idx],
        quat_to_dcm(np.asarray(traj.q_nb, float)[idx]),
        np.asarray(traj.omega_ib_b, float)[idx],
    )
