"""Monte-Carlo calibration of the per-sensor F_S thresholds under a false-alarm budget.

ALGORITHMS 7: on healthy flights flown with a correct model, P(a unit is ``failed``) <= 1e-3
and P(``degraded``) <= 1e-2 per flight-hour. The law of max F_S is not known in closed form
(smoother residuals are autocorrelated), so :func:`calibrate` simulates healthy one-hour flights
of the given profile and model, takes each flight-hour's maximum F_S per sensor, fits a Gumbel
distribution to those maxima, and sets each threshold at the (1 - budget) quantile. The
result is stored with the sensor model (``tolerances``) and reported with each analysis.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from navhealth import __version__
from navhealth.estimation import I_SENSORS, FilterOptions, run_forward, smooth
from navhealth.sensor_model import SENSORS, SensorModel
from navhealth.simulation import simulate_flight

from .profile import CALIBRATION_CLASS, FlightProfile, model_fingerprint
from .sensors import STEP_S, WINDOW_S, sensor_series

#: default false-alarm budgets per unit and flight-hour. ALGORITHMS 7 allows 1e-2 for degraded
#: per unit; with seven units a flight would then show some degraded unit in ~7 % of healthy
#: flight-hours, above the 5 % of flights issue 4 accepts, so the default is 4e-3 (~3 %).
BUDGET_FAILED = 1e-3
BUDGET_DEGRADED = 4e-3
#: seeds of the calibration flights start here; tests and validations use seeds below 10000
CALIBRATION_SEED0 = 900_000


def flight_maxima(
    model: SensorModel,
    seeds: Sequence[int],
    *,
    duration_s: float = 3600.0,
    imu_hz: float = 100.0,
    gnss_hz: float = 10.0,
    options: FilterOptions | None = None,
    window_s: float = WINDOW_S,
    step_s: float = STEP_S,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, list[float]]:
    """Maximum F_S per sensor of healthy simulated flights (truth model = filter model)."""
    out: dict[str, list[float]] = {s: [] for s in SENSORS}
    for n, seed in enumerate(seeds):
        log = simulate_flight(
            duration_s=duration_s, seed=int(seed), true_model=model, imu_hz=imu_hz, gnss_hz=gnss_hz
        )
        sm = smooth(run_forward(log, model, options))
        for s, name in enumerate(SENSORS):
            ser = sensor_series(sm.t, sm.beta_s[:, I_SENSORS + s], window_s=window_s, step_s=step_s)
            out[name].append(ser.F_s_max if ser.F_s_max is not None else math.nan)
        if progress:
            progress(n + 1, len(seeds))
    return out


def thresholds_from_maxima(
    maxima: Mapping[str, Sequence[float]],
    *,
    hours_per_flight: float = 1.0,
    budget_failed: float = BUDGET_FAILED,
    budget_degraded: float = BUDGET_DEGRADED,
) -> dict[str, dict[str, Any]]:
    """Gumbel-fit thresholds per sensor from per-flight maxima of F_S.

    The maxima of flights of ``hours_per_flight`` hours are fitted; a per-hour budget p maps
    to the per-flight exceedance probability ``1 - (1 - p)^hours``.
    """
    from scipy.stats import gumbel_r  # here: scipy.stats costs ~1 s to import per analysis

    out: dict[str, dict[str, Any]] = {}
    for name, values in maxima.items():
        v = np.asarray(values, dtype=float)
        v = v[np.isfinite(v)]
        if len(v) < 10:
            raise ValueError(f"{name}: {len(v)} usable flight maxima; calibration needs >= 10")
        loc, scale = gumbel_r.fit(v)
        p_f = 1.0 - (1.0 - budget_failed) ** hours_per_flight
        p_d = 1.0 - (1.0 - budget_degraded) ** hours_per_flight
        out[name] = {
            "failed": float(gumbel_r.isf(p_f, loc, scale)),
            "degraded": float(gumbel_r.isf(p_d, loc, scale)),
            "gumbel_loc": float(loc),
            "gumbel_scale": float(scale),
            "max_observed": float(v.max()),
            "median_observed": float(np.median(v)),
        }
    return out


def calibrate(
    model: SensorModel,
    *,
    flight_hours: int = 50,
    profile: FlightProfile | None = None,
    flight_s: float = 3600.0,
    seed0: int = CALIBRATION_SEED0,
    options: FilterOptions | None = None,
    window_s: float = WINDOW_S,
    step_s: float = STEP_S,
    budget_failed: float = BUDGET_FAILED,
    budget_degraded: float = BUDGET_DEGRADED,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Derive the per-sensor F_S thresholds for ``model`` on the maneuvering profile.

    Parameters
    ----------
    model : SensorModel
        The model both simulated (as truth) and assumed by the filter.
    flight_hours : int
        Number of healthy flights of ``flight_s`` (>= 50 one-hour flights recommended).
    profile : FlightProfile, optional
        IMU and GNSS rates of the simulated flights (default 100 Hz / 10 Hz); its ``kind``
        must be the calibration flights' class, ``maneuvering``.
    flight_s : float
        Length of each flight [s]; the per-hour budgets are mapped to it (shorter flights make
        a cheaper, coarser calibration, as the tests use).
    seed0 : int
        First seed; seeds ``seed0 .. seed0 + flight_hours - 1`` are used (keep them disjoint
        from any test's).

    Returns
    -------
    dict
        The ``tolerances`` block of a sensor model: window, step, budgets, thresholds per
        sensor, how they were calibrated, and ``calibrated_for`` (the profile and the model's
        fingerprint, checked by :func:`~navhealth.diagnostics.tolerances.tolerances_for`).
    """
    if flight_hours < 10:
        raise ValueError("calibration needs at least 10 flights")
    profile = profile or FlightProfile(100.0, 10.0, CALIBRATION_CLASS)
    if profile.kind != CALIBRATION_CLASS:
        raise ValueError(
            f"calibration simulates {CALIBRATION_CLASS} flights; profile kind {profile.kind!r}"
            " has no simulator here"
        )
    if not (flight_s >= 2 * window_s):
        raise ValueError(f"calibration flights of {flight_s} s are shorter than two F_S windows")
    t0 = time.perf_counter()
    seeds = range(seed0, seed0 + flight_hours)
    maxima = flight_maxima(
        model, seeds, duration_s=flight_s, imu_hz=profile.imu_hz, gnss_hz=profile.gnss_hz,
        options=options, window_s=window_s, step_s=step_s, progress=progress,
    )  # fmt: skip
    return calibration_block(
        model,
        maxima,
        profile=profile,
        flight_s=flight_s,
        seeds=seeds,
        window_s=window_s,
        step_s=step_s,
        budget_failed=budget_failed,
        budget_degraded=budget_degraded,
        seconds=time.perf_counter() - t0,
    )


def calibration_block(
    model: SensorModel,
    maxima: Mapping[str, Sequence[float]],
    *,
    profile: FlightProfile,
    flight_s: float,
    seeds: Sequence[int],
    window_s: float = WINDOW_S,
    step_s: float = STEP_S,
    budget_failed: float = BUDGET_FAILED,
    budget_degraded: float = BUDGET_DEGRADED,
    seconds: float = math.nan,
) -> dict[str, Any]:
    """The ``tolerances`` block from per-flight F_S maxima (as :func:`flight_maxima` gives
    them, possibly computed in parallel by the caller), recording what it was made for."""
    sensors = thresholds_from_maxima(
        maxima,
        hours_per_flight=flight_s / 3600.0,
        budget_failed=budget_failed,
        budget_degraded=budget_degraded,
    )
    n = len(seeds)
    return {
        "statistic": "F_S_max",
        "window_s": window_s,
        "step_s": step_s,
        "budget_per_flight_hour": {"failed": budget_failed, "degraded": budget_degraded},
        "sensors": sensors,
        "calibration": {
            "method": "Gumbel fit to per-flight-hour maxima of F_S on healthy simulated flights",
            "profile": f"reference_flight {flight_s:g} s {profile.describe()}",
            "flights": n,
            "flight_hours": round(n * flight_s / 3600.0, 3),
            "seeds": [int(min(seeds)), int(max(seeds))],
            "navhealth": __version__,
            "seconds": round(seconds, 1) if math.isfinite(seconds) else None,
        },
        "calibrated_for": dict(profile.to_json(), model_fingerprint=model_fingerprint(model)),
    }
