"""The filter's epoch grid, built from the measurement times.

Every GNSS fix and every baro sample the filter uses is processed at its own time of
validity: the epochs end at those times (an IMU interval that holds one is split by the
mechanization, :mod:`._span_kernels`). Where the measurements are sparser than
``filter_dt``, a filler grid (the IMU samples nearest ``t0 + j round(filter_dt / dt_imu) dt_imu``,
on a uniform record every ``round(filter_dt / dt_imu)``-th sample as before) keeps
the covariance propagation steps short; a filler point not farther than ``filter_dt / 2`` from a
measurement epoch is dropped, so at 10 Hz GNSS and ``filter_dt = 0.1 s`` the epoch count is
the same as with the old grid whatever the fixes' phase, and on a flight whose fixes fall on
the old grid the grid is the old one exactly. At 20 Hz GNSS there are twice as many epochs.

Tolerances
----------
* A measurement time within :data:`SNAP_S` of an IMU sample time is moved onto it (no split
  shorter than a microsecond); the kernel extrapolates the remaining offset.
* A baro sample within :data:`BARO_SHARE_S` of a GNSS epoch shares it (its altitude is
  extrapolated by ``v_d * lag``, exact to first order; at 2 ms the second-order error is
  ``a_d lag^2 / 2 < 0.1 mm``); otherwise it gets an epoch of its own.
* Measurements before the first IMU sample are processed at epoch 0, those after the last
  one are not used.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: a measurement this close to an IMU sample time is processed at that sample [s]
SNAP_S = 1e-6
#: a baro sample this close to a GNSS epoch shares it [s]
BARO_SHARE_S = 2e-3


class EpochGrid(NamedTuple):
    """Filter epochs and the epoch at which each measurement is processed."""

    t: FloatArray  #: (E,) epoch end times [s]
    k: IntArray  #: (E,) IMU sample whose interval (t[k-1], t[k]] holds the epoch end
    gnss_ep: IntArray  #: (G,) epoch of each GNSS fix (E: not used)
    air_ep: IntArray  #: (B,) epoch of each baro sample (E: not used)


def _snap(t_imu: FloatArray, tm: FloatArray) -> FloatArray:
    """Measurement times clipped to [t_imu[0], ...] and snapped onto IMU samples within SNAP_S."""
    tm = np.maximum(tm, t_imu[0])
    k = np.clip(np.searchsorted(t_imu, tm, "left"), 1, len(t_imu) - 1)
    hi = t_imu[k]
    lo = t_imu[k - 1]
    out = tm.copy()
    near_hi = np.abs(hi - tm) <= SNAP_S
    near_lo = ~near_hi & (np.abs(tm - lo) <= SNAP_S)
    out[near_hi] = hi[near_hi]
    out[near_lo] = lo[near_lo]
    return out


def _merge_close(ts: FloatArray, tol: float) -> FloatArray:
    """Sorted unique times without those closer than tol to their predecessor."""
    u = np.sort(ts)  # (already sorted in practice: cheap)
    return u[np.concatenate([[True], np.diff(u) > tol])] if u.size > 1 else u


def _assign(ep_t: FloatArray, tm: FloatArray, tol: float) -> IntArray:
    """Index of the epoch nearest each time when within tol, else len(ep_t)."""
    E = ep_t.size
    j = np.clip(np.searchsorted(ep_t, tm), 1, E - 1) if E > 1 else np.zeros(tm.size, np.int64)
    lo = j - 1 if E > 1 else j
    pick = np.where(np.abs(ep_t[lo] - tm) <= np.abs(ep_t[j] - tm), lo, j)
    ok = np.abs(ep_t[pick] - tm) <= tol
    return np.where(ok, pick, E).astype(np.int64)


def epoch_grid(
    t_imu: FloatArray,
    filter_dt: float,
    gnss_t: FloatArray,
    air_t: FloatArray | None = None,
) -> EpochGrid:
    """Epochs at the measurement times, with a filler grid where they are sparse.

    Parameters
    ----------
    t_imu : ndarray, shape (N,)
        IMU sample times [s], strictly increasing, N >= 2.
    filter_dt : float
        Longest covariance step wanted between measurements [s] (the filler grid).
    gnss_t : ndarray, shape (G,)
        GNSS times of validity [s], non-decreasing.
    air_t : ndarray, shape (B,), optional
        Baro sample times [s], non-decreasing; None or empty when baro is not used.

    Returns
    -------
    EpochGrid
    """
    t_imu = np.asarray(t_imu, float)
    gnss_t = np.asarray(gnss_t, float)
    air = np.zeros(0) if air_t is None else np.asarray(air_t, float)
    for name, x in (("GNSS", gnss_t), ("baro", air)):
        if x.size > 1 and np.any(np.diff(x) < 0):
            i = int(np.flatnonzero(np.diff(x) < 0)[0]) + 1
            raise ValueError(f"{name} times must not decrease (row {i}: {x[i]:.6f} s)")
    t0, t_end = float(t_imu[0]), float(t_imu[-1])
    g_in = gnss_t[gnss_t <= t_end + SNAP_S]
    g_snap = _snap(t_imu, g_in)
    g_ep_t = _merge_close(g_snap, SNAP_S)
    a_in = air[air <= t_end + SNAP_S]
    a_snap = _snap(t_imu, a_in)
    if g_ep_t.size and a_snap.size:
        shared = _assign(g_ep_t, a_snap, BARO_SHARE_S) < g_ep_t.size
    else:
        shared = np.zeros(a_snap.size, bool)
    a_ep_t = _merge_close(a_snap[~shared], SNAP_S)
    meas = _merge_close(np.concatenate([g_ep_t, a_ep_t]), 0.0)
    dt_imu = float(np.median(np.diff(t_imu)))
    step = max(1, int(round(filter_dt / dt_imu))) * dt_imu
    # filler times t0 + j step on the nearest IMU samples (on a uniform record: every
    # step-th sample, the grid of earlier versions; on a record with gaps it keeps to time)
    ft = t0 + np.arange(int(np.floor((t_end - t0) / step + 1e-9)) + 1) * step
    j = np.clip(np.searchsorted(t_imu, ft), 1, len(t_imu) - 1)
    j = np.where(np.abs(t_imu[j - 1] - ft) <= np.abs(t_imu[j] - ft), j - 1, j)
    fill = t_imu[j[np.concatenate([[True], np.diff(j) > 0])]]
    if meas.size:
        j = np.searchsorted(meas, fill)
        left = meas[np.maximum(j - 1, 0)]
        right = meas[np.minimum(j, meas.size - 1)]
        d = np.minimum(np.abs(fill - left), np.abs(fill - right))
        fill = fill[d > 0.5 * filter_dt + SNAP_S]
    ep_t = _merge_close(np.concatenate([fill, meas, [t0, t_end]]), SNAP_S)
    k = np.searchsorted(t_imu, ep_t, "left").astype(np.int64)
    E = ep_t.size
    gnss_ep = np.full(gnss_t.size, E, np.int64)
    gnss_ep[: g_in.size] = _assign(ep_t, g_snap, SNAP_S)
    air_ep = np.full(air.size, E, np.int64)
    air_ep[: a_in.size] = _assign(ep_t, a_snap, BARO_SHARE_S)
    return EpochGrid(t=ep_t, k=k, gnss_ep=gnss_ep, air_ep=air_ep)
