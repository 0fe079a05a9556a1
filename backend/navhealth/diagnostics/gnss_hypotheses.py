"""GNSS fault hypotheses: a velocity bias or a position drift, told apart by the INS.

A receiver reports position and velocity from different observables (pseudorange and
Doppler/carrier), and the two must agree: the integral of the reported velocity minus the
change of the reported position, D(t), stays within the position noise (metres) on a healthy
flight. A velocity bias b from t0 makes D grow as b (t - t0); a position drift r from t0 as
-r (t - t0). The GNSS alone cannot say which (:func:`gnss_drift` measures the rate and the
onset), but the INS can: an IMU fault that biased the INS velocity would also drift its
position, so a velocity-only bias is explained by no INS hypothesis, and a position-only drift
by none either. Each GNSS hypothesis is the flight with the fitted error removed from the
GNSS record, re-filtered with the current model; its innovation likelihood gain competes with
the IMU sensors' (:func:`isolation.isolate_faults`). This does not count gross outliers.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navhealth.estimation import FilterOptions, run_forward
from navhealth.flightlog.log import FlightLog
from navhealth.kinematics.earth import radii
from navhealth.sensor_model import SensorModel

from .fault_shapes import MIN_TAIL_S, change_curves
from .hypotheses import FaultHypothesis

FloatArray = NDArray[np.float64]

#: a GNSS position/velocity disagreement growing faster than this is a fault candidate
#: [m/s]. Healthy 20-min flights drift by 0.9-3.2 mm/s (seeds 33, 34: the trapezoid integral
#: of a manoeuvring velocity), the acceptance's smallest position ramp is 1 cm/s
GNSS_DRIFT_MIN_MPS = 0.01

#: the onset's likelihood search: this far either side of D's kink, on this grid, then 1 s
#: [s]. D's kink dated 20-mm/s ramps 5-110 s off (seeds 33, 34), 80-mm/s steps 13-19 s off
ONSET_SEARCH_S = {"step": 40.0, "ramp": 120.0}
ONSET_COARSE_S = {"step": 4.0, "ramp": 8.0}

#: the hypotheses' kinds: a velocity step (bias) and a position ramp (drift)
GNSS_KINDS = {"step": "velocity", "ramp": "position"}


@dataclass(frozen=True)
class GnssDrift:
    """A growing disagreement between the GNSS position and velocity channels."""

    onset_s: float
    rate_mps: FloatArray  #: (3,) NED rate of D = integral(v) - change(position)
    noise_m: FloatArray  #: (3,) rms residual of D about the fit


def gnss_discrepancy(log: FlightLog) -> tuple[FloatArray, FloatArray]:
    """D(t) (E, 3) NED [m]: trapezoid integral of the reported velocity minus the change of
    the reported position (latitude and longitude turned into metres with the local radii)."""
    g = log.gnss
    lat = np.radians(np.asarray(g.lat_deg, dtype=float))
    lon = np.radians(np.asarray(g.lon_deg, dtype=float))
    h = np.asarray(g.alt_m, dtype=float)
    rm, rn = radii(lat)
    mid = 0.5 * (h[1:] + h[:-1])
    dn = np.diff(lat) * (0.5 * (rm[1:] + rm[:-1]) + mid)
    de = np.diff(lon) * (0.5 * (rn[1:] + rn[:-1]) + mid) * np.cos(0.5 * (lat[1:] + lat[:-1]))
    dd = -np.diff(h)
    dt = np.diff(np.asarray(g.t, dtype=float))[:, None]
    v = np.asarray(g.v_n, dtype=float)
    step = 0.5 * (v[1:] + v[:-1]) * dt - np.column_stack([dn, de, dd])
    return np.asarray(g.t, dtype=float), np.vstack([np.zeros(3), np.cumsum(step, axis=0)])


def gnss_drift(log: FlightLog, *, min_rate_mps: float = GNSS_DRIFT_MIN_MPS) -> GnssDrift | None:
    """The GNSS channels' disagreement as a ramp from a common onset, or None below the rate.

    Each axis of D is fitted as 0 before t0 and rate (t - t0) after; the common onset
    minimizes the sum of the axes' residuals, each scaled by its own best fit's residual
    variance. Needs 2 minutes of fixes.
    """
    t, D = gnss_discrepancy(log)
    if len(t) < 3 or t[-1] - t[0] < 120.0:
        return None
    curves = [change_curves(t, D[:, a], "ramp") for a in range(3)]
    valid = t <= t[-1] - MIN_TAIL_S
    noise2 = np.array([max(float(np.min(sse[valid])) / len(t), 1e-6) for _, sse in curves])
    J = sum(sse / n2 for (_, sse), n2 in zip(curves, noise2, strict=True))
    j = int(np.argmin(np.where(valid, J, np.inf)))
    rate = np.array([mag[j] for mag, _ in curves])
    if not np.linalg.norm(rate) > min_rate_mps:
        return None
    return GnssDrift(float(t[j]), rate, np.sqrt(noise2))


def correct_gnss(log: FlightLog, kind: str, onset_s: float, rate_mps: FloatArray) -> FlightLog:
    """The flight with a GNSS velocity bias (``step``) or position drift (``ramp``) removed.

    ``rate_mps`` is the rate of D (:class:`GnssDrift`): a velocity bias b = rate, a position
    drift r = -rate (NED).
    """
    g = log.gnss
    t = np.asarray(g.t, dtype=float)
    after = np.clip(t - onset_s, 0.0, None)
    rate = np.asarray(rate_mps, dtype=float)
    if kind == "step":
        v = np.array(g.v_n, dtype=float, copy=True)
        v[t >= onset_s] -= rate
        return replace(log, gnss=replace(g, v_n=v))
    if kind != "ramp":
        raise ValueError(f"a GNSS hypothesis is a velocity step or a position ramp, not {kind!r}")
    lat = np.radians(np.asarray(g.lat_deg, dtype=float))
    h = np.asarray(g.alt_m, dtype=float)
    rm, rn = radii(lat)
    # the reported position carries -rate (t - t0) NED metres more than the truth: add it back
    dn, de, dd = (rate[a] * after for a in range(3))
    lat_c = np.degrees(lat + dn / (rm + h))
    lon_c = np.asarray(g.lon_deg, dtype=float) + np.degrees(de / ((rn + h) * np.cos(lat)))
    return replace(log, gnss=replace(g, lat_deg=lat_c, lon_deg=lon_c, alt_m=h - dd))


def gnss_hypothesis(
    log: FlightLog,
    model: SensorModel,
    options: FilterOptions,
    drift: GnssDrift,
    kind: str,
    *,
    base_loglik: float,
    loglik: Any,
) -> FaultHypothesis:
    """One GNSS hypothesis (``step``: velocity bias, ``ramp``: position drift) and its GLR.

    Raises ValueError when the re-filtered flight diverges.
    """
    opts = replace(options, keep_covariance=False)

    def run(t0: float) -> tuple[float, FlightLog, Any]:
        fixed = correct_gnss(log, kind, t0, drift.rate_mps)
        rec = run_forward(fixed, model, opts)
        return loglik(rec), fixed, rec

    # D's kink dates the onset to tens of seconds (position noise over the rate), and a
    # velocity step removed at the wrong time leaves a jump the INS does not see: the onset is
    # the likelihood's maximum, on a coarse then a fine grid around the kink
    # (a position ramp starts without a jump: its kink is the vaguer, its search the wider)
    span, coarse = ONSET_SEARCH_S[kind], ONSET_COARSE_S[kind]
    half = coarse / 2.0
    best = (*run(drift.onset_s), drift.onset_s)
    for offsets in (np.arange(-span, span + 1e-9, coarse), np.arange(-half, half + 0.5, 1.0)):
        centre = best[3]
        grid = centre + offsets
        for t0 in grid:
            if abs(t0 - centre) < 1e-9 or t0 <= float(log.gnss.t[0]):
                continue
            try:
                cand = (*run(float(t0)), float(t0))
            except ValueError:
                continue
            if cand[0] > best[0]:
                best = cand
    ll, fixed, rec, t0 = best
    vec = drift.rate_mps if kind == "step" else -drift.rate_mps
    return FaultHypothesis(
        "gnss", kind, t0, float(np.linalg.norm(vec)), fixed, model, rec, ll - base_loglik,
        channel=GNSS_KINDS[kind], vector=[float(v) for v in vec],
    )  # fmt: skip
