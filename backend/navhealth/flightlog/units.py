"""Unit checks of the IMU channels from the log's own magnitudes (issue 16, L).

A log whose accelerometer is in g instead of m/s^2, or whose gyro is in deg/s instead of
rad/s, parses and passes every range check, and the analysis then condemns healthy sensors.
:func:`check_units` looks for evidence in the log itself:

* **Accelerometer.** Over a whole flight the specific force ``f = a - g`` has a magnitude
  near local gravity gamma (~9.8 m/s^2) most of the time: level flight, climbs and turns
  stay within ~0.5-2 g. A median ``|f|`` between 0.5 and 1.5 means the vehicle fell at
  ~0.9 g for most of the log - impossible - and is exactly what g units give (median ~1):
  *proof*. A median outside ``[0.8, 1.25] gamma`` otherwise is *suggestive* (warning).
* **Gyro.** In a turn the rotation about the apparent vertical (the direction of the mean
  specific force) over a window equals the change of the GNSS track angle times cos(bank)
  (coordinated turn; the drift angle changes slowly). Fitting the gyro's integrated rotation
  about that axis against the signed GNSS track change over the turning windows gives a slope
  ``k`` near 1 (0.5-2) for rad/s and near 180/pi = 57.3 for deg/s. ``k`` in [20, 200] with
  a tight fit (correlation >= 0.8) over at least 90 degrees of turning is *proof* of deg/s;
  a median ``|omega|`` above 5 rad/s (286 deg/s over half the log) is proof that the channel
  is not rad/s; a loose fit, too little turning, or a median ``|omega|`` above 1 rad/s
  (57 deg/s, sustained: not an aircraft) is only *suggestive*. The earth rate (7.3e-5 rad/s)
  is not used: the bias of a MEMS gyro (10-1000 deg/h) hides it, so a stationary stretch
  proves nothing.

Everything here reads the arrays it is given; no settings, no I/O.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..kinematics.earth import normal_gravity
from .log import FlightLog

FloatArray = NDArray[np.float64]

#: median |f| [m/s^2] in this band is the signature of an accelerometer in g
G_UNITS_BAND = (0.5, 1.5)
#: median |f| / gamma outside this band is suggestive of a wrong scale
FORCE_PLAUSIBLE = (0.8, 1.25)
#: gyro-to-track slope in this band proves deg/s; in the consistent band, rad/s
DEG_SLOPE_BAND = (20.0, 200.0)
RAD_SLOPE_BAND = (0.5, 2.0)
#: the fit must explain the turns this well (uncentred correlation)
MIN_CORRELATION = 0.8
#: at least this much turning [rad] in at least this many windows for a gyro verdict
MIN_TURNING_RAD = np.pi / 2
MIN_TURNING_WINDOWS = 5
#: a window turns when its track rate is at least this [rad/s] (1.1 deg/s)
TURN_RATE = 0.02
#: windows of about this length [s] between GNSS fixes; fixes slower than this are used as is
WINDOW_S = 2.0
#: the track angle is used only above this ground speed [m/s]
MIN_SPEED = 5.0
#: median |omega| above this [rad/s] is suggestive of deg/s ...
MAX_MEDIAN_RATE = 1.0
#: ... and above this (286 deg/s over half the log: no vehicle that carries a GNSS), proof
PROOF_MEDIAN_RATE = 5.0
#: shortest IMU record judged [s]
MIN_DURATION_S = 10.0

DEG = 180.0 / np.pi


class UnitEvidence(NamedTuple):
    """What :func:`check_units` found; each string names the channel and the evidence."""

    #: proofs of a wrong unit: the log must be refused
    errors: list[str]
    #: suggestive evidence: the analysis runs, and its report carries these
    warnings: list[str]
    #: median |f| [m/s^2]; NaN when not judged
    median_force: float
    #: local normal gravity [m/s^2]
    gravity: float
    #: gyro rotation about the apparent vertical per radian of GNSS track change; NaN if none
    gyro_slope: float
    #: uncentred correlation of that fit; NaN if none
    gyro_correlation: float
    #: total GNSS track change over the turning windows [rad]
    turning_rad: float
    #: median |omega| [rad/s]; NaN when not judged
    median_rate: float


def check_units(
    t: FloatArray,
    dv: FloatArray,
    dtheta: FloatArray,
    t_gnss: FloatArray,
    v_n: FloatArray,
    *,
    rate_hz: float,
    lat_deg: float,
    alt_m: float,
) -> UnitEvidence:
    """Evidence that the IMU increments are in the wrong unit (g, deg/s).

    Parameters
    ----------
    t : ndarray, shape (N,)
        IMU epochs [s], strictly increasing.
    dv, dtheta : ndarray, shape (N, 3)
        Velocity [m/s] and angle [rad] increments over ``(t[k-1], t[k]]``, body FRD (as the
        log claims them).
    t_gnss : ndarray, shape (M,)
        GNSS fix times [s], increasing.
    v_n : ndarray, shape (M, 3)
        GNSS velocity, NED [m/s].
    rate_hz : float
        IMU rate [Hz]; the first increment spans ``1 / rate_hz``.
    lat_deg, alt_m : float
        Where the flight starts (for local gravity).

    Returns
    -------
    UnitEvidence
        ``errors`` when the log's magnitudes prove a wrong unit, ``warnings`` when they only
        suggest one.
    """
    t = np.asarray(t, float)
    dv, dtheta = np.asarray(dv, float), np.asarray(dtheta, float)
    t_gnss, v_n = np.asarray(t_gnss, float), np.asarray(v_n, float)
    if dv.shape != (t.size, 3) or dtheta.shape != (t.size, 3) or v_n.shape != (t_gnss.size, 3):
        raise ValueError(
            f"need t (N,), dv and dtheta (N, 3), t_gnss (M,), v_n (M, 3); got {t.shape}, "
            f"{dv.shape}, {dtheta.shape}, {t_gnss.shape}, {v_n.shape}"
        )
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive; got {rate_hz}")
    gamma = float(normal_gravity(np.radians(lat_deg), alt_m))
    nan = float("nan")
    errors: list[str] = []
    warnings: list[str] = []
    if t.size < 2 or t[-1] - t[0] < MIN_DURATION_S:
        return UnitEvidence(errors, warnings, nan, gamma, nan, nan, 0.0, nan)

    dt = np.empty(t.size)
    dt[0] = 1.0 / rate_hz
    dt[1:] = np.diff(t)
    ok = np.isfinite(dt) & (dt > 0) & np.isfinite(dv).all(axis=1) & np.isfinite(dtheta).all(axis=1)
    if np.count_nonzero(ok) < 2:
        return UnitEvidence(errors, warnings, nan, gamma, nan, nan, 0.0, nan)
    # magnitudes only (no (N, 3) copies of a long log): |f| = |dv| / dt, |omega| = |dtheta| / dt
    dv_ok, dth_ok = (dv, dtheta) if ok.all() else (dv[ok], dtheta[ok])
    mag_f = np.sqrt(np.einsum("ij,ij->i", dv_ok, dv_ok)) / dt[ok]
    mag_w = np.sqrt(np.einsum("ij,ij->i", dth_ok, dth_ok)) / dt[ok]

    med_f = float(np.median(mag_f))
    lo, hi = G_UNITS_BAND
    if lo <= med_f <= hi:
        errors.append(
            f"accelerometer: median |specific force| over the log is {med_f:.3g} m/s^2 but "
            f"local gravity is {gamma:.4g} m/s^2 (ratio {med_f / gamma:.3f}, about 1/g): the "
            "channel is in g, not m/s^2 (multiply by 9.80665)"
        )
    elif not FORCE_PLAUSIBLE[0] <= med_f / gamma <= FORCE_PLAUSIBLE[1]:
        warnings.append(
            f"accelerometer: median |specific force| over the log is {med_f:.3g} m/s^2, "
            f"{med_f / gamma:.2f} x local gravity ({gamma:.4g} m/s^2); expected about 1: "
            "check the channel's unit and scale"
        )

    med_w = float(np.median(mag_w))
    slope, corr, turning, n_turns = _gyro_vs_track(t, dv, dtheta, t_gnss, v_n)
    enough = turning >= MIN_TURNING_RAD and n_turns >= MIN_TURNING_WINDOWS
    fit = (
        f"the gyro's rotation about the apparent vertical is {slope:.3g} x the GNSS track "
        f"change over {n_turns} turning windows ({np.degrees(turning):.0f} deg of turns, "
        f"correlation {corr:.2f}); about 1 for rad/s, {DEG:.1f} for deg/s"
    )
    if enough and corr >= MIN_CORRELATION and DEG_SLOPE_BAND[0] <= slope <= DEG_SLOPE_BAND[1]:
        errors.append(f"gyro: {fit}: the channel is in deg/s, not rad/s (multiply by pi/180)")
    elif enough and corr >= 0.5 and slope > 3 * RAD_SLOPE_BAND[1]:
        warnings.append(f"gyro: {fit}: check the channel's unit and scale")
    elif med_w > PROOF_MEDIAN_RATE:
        errors.append(
            f"gyro: median |angular rate| over the log is {med_w:.3g} rad/s "
            f"({np.degrees(med_w):.0f} deg/s), impossible for a flying vehicle: the channel is "
            f"not in rad/s (as deg/s: a median of {med_w:.3g} deg/s; multiply by pi/180)"
        )
    elif med_w > MAX_MEDIAN_RATE and not (
        enough and corr >= MIN_CORRELATION and RAD_SLOPE_BAND[0] <= slope <= RAD_SLOPE_BAND[1]
    ):
        warnings.append(
            f"gyro: median |angular rate| over the log is {med_w:.3g} rad/s "
            f"({np.degrees(med_w):.0f} deg/s), implausible for an aircraft and plausible as "
            "deg/s: check the channel's unit"
        )
    return UnitEvidence(errors, warnings, med_f, gamma, slope, corr, turning, med_w)


def _gyro_vs_track(
    t: FloatArray, dv: FloatArray, dtheta: FloatArray, t_gnss: FloatArray, v_n: FloatArray
) -> tuple[float, float, float, int]:
    """Slope and correlation of gyro vertical rotation on GNSS track change, turning windows.

    Returns ``(k, rho, total |d chi| [rad], windows)``; k and rho NaN without turning windows.
    """
    nan = float("nan")
    good = np.isfinite(t_gnss) & np.isfinite(v_n).all(axis=1)
    tg, vg = t_gnss[good], v_n[good]
    inside = (tg > t[0]) & (tg <= t[-1])
    tg, vg = tg[inside], vg[inside]
    if tg.size < 2:
        return nan, nan, 0.0, 0
    # window edges: the first fix at or after every WINDOW_S step
    edges = np.unique(np.searchsorted(tg, np.arange(tg[0], tg[-1] + WINDOW_S, WINDOW_S)))
    edges = edges[edges < tg.size]
    ta, tb = tg[edges[:-1]], tg[edges[1:]]
    va, vb = vg[edges[:-1]], vg[edges[1:]]
    speed_a, speed_b = np.hypot(va[:, 0], va[:, 1]), np.hypot(vb[:, 0], vb[:, 1])
    chi_a, chi_b = np.arctan2(va[:, 1], va[:, 0]), np.arctan2(vb[:, 1], vb[:, 0])
    dchi = np.angle(np.exp(1j * (chi_b - chi_a)))  # wrapped to (-pi, pi]
    span = tb - ta
    use = (
        (speed_a >= MIN_SPEED)
        & (speed_b >= MIN_SPEED)
        & (span > 0)
        & (span <= 3 * WINDOW_S)
        & (np.abs(dchi) >= TURN_RATE * span)
    )
    if not use.any():
        return nan, nan, 0.0, 0
    # integrals over (ta, tb] from cumulative sums of the increments
    bad = np.logical_not(np.isfinite(dv).all(axis=1) & np.isfinite(dtheta).all(axis=1))
    c_dv = np.vstack([np.zeros(3), np.cumsum(np.where(bad[:, None], 0.0, dv), axis=0)])
    c_th = np.vstack([np.zeros(3), np.cumsum(np.where(bad[:, None], 0.0, dtheta), axis=0)])
    ia = np.searchsorted(t, ta[use], side="right")
    ib = np.searchsorted(t, tb[use], side="right")
    dv_w = c_dv[ib] - c_dv[ia]  # integral of f dt over the window
    th_w = c_th[ib] - c_th[ia]  # integral of omega dt
    norm = np.linalg.norm(dv_w, axis=1)
    keep = norm > 0
    x = dchi[use][keep]
    # rotation about the apparent vertical -f/|f| (body "down" in level flight: a right turn,
    # d chi > 0, is a positive rotation about it)
    a = -np.einsum("ij,ij->i", th_w[keep], dv_w[keep]) / norm[keep]
    if x.size == 0:
        return nan, nan, 0.0, 0
    sxx, sxa, saa = float(x @ x), float(x @ a), float(a @ a)
    k = sxa / sxx  # least squares through the origin: k = sum(a x) / sum(x^2)
    rho = sxa / np.sqrt(sxx * saa) if saa > 0 else 0.0
    return k, float(rho), float(np.abs(x).sum()), int(x.size)


#: manifest ``extra`` key holding the unit warnings of a log (the report lists them)
WARNINGS_KEY = "unit_warnings"


def log_unit_evidence(log: FlightLog) -> UnitEvidence:
    """:func:`check_units` on a read :class:`FlightLog` (any source format)."""
    m = log.manifest
    return check_units(
        log.imu.t,
        log.imu.dv,
        log.imu.dtheta,
        log.gnss.t,
        log.gnss.v_n,
        rate_hz=m.imu_rate_hz,
        lat_deg=m.initial.lat_deg,
        alt_m=m.initial.alt_m,
    )


def with_unit_warnings(log: FlightLog, warnings: list[str]) -> FlightLog:
    """``log`` with ``manifest.extra[WARNINGS_KEY]`` set to ``warnings`` (removed when none)."""
    extra = {k: v for k, v in log.manifest.extra.items() if k != WARNINGS_KEY}
    if warnings:
        extra[WARNINGS_KEY] = list(warnings)
    if extra == log.manifest.extra:
        return log
    return dataclasses.replace(log, manifest=dataclasses.replace(log.manifest, extra=extra))
