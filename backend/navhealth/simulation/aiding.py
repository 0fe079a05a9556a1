"""GNSS fixes and baro altitude of a simulated flight (the aiding half of ``simulate_flight``).

See :mod:`navhealth.simulation.flight` for the error models; the time-correlated GNSS errors
are :mod:`navhealth.simulation.gnss_errors`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from navhealth.flightlog.log import AirData, GnssData
from navhealth.kinematics.earth import radii
from navhealth.sensor_model import SensorModel
from navhealth.simulation.faults import (
    FaultSpec,
    active_mask,
    hold_frozen,
    resolve_magnitude,
    sampled_offset,
    stuck_mask,
)
from navhealth.simulation.gnss_errors import GnssCorrelated, correlated_errors
from navhealth.simulation.gnss_timing import Timing, state_on_samples
from navhealth.simulation.sampling import antenna, state_at

__all__ = ["aiding"]

# random-stream keys: (seed, unit, part), shared with navhealth.simulation.flight
_UNIT_GNSS, _UNIT_BARO, _UNIT_FAULT = 10, 11, 100
_PART_CORRELATED = (4, 5, 6)  # GNSS unit parts (0-3: position, velocity, outliers, jitter)


def _stream(seed: int, unit: int, part: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, unit, part]))


def aiding(
    traj: Any,
    fixes: tuple[np.ndarray, np.ndarray | None],
    timing: Timing,
    model: SensorModel,
    by_sensor: dict[str, list[FaultSpec]],
    specs: list[FaultSpec],
    seed: int,
    ideal: bool,
    outages: list[tuple[float, float]],
    outlier_rate: float,
    outlier_size: float,
    with_baro: bool,
    correlated: GnssCorrelated | None = None,
) -> tuple[GnssData, AirData | None]:
    """GNSS fixes and baro altitude at the times of validity ``fixes = (t, IMU index or None)``."""
    tg, idx = fixes
    m = tg.size
    if idx is not None:  # on IMU samples: the trajectory's own values
        lat = np.asarray(traj.lat, float)[idx]
        lon = np.asarray(traj.lon, float)[idx]
        h = np.asarray(traj.h, float)[idx]
        v = np.asarray(traj.v_n, float)[idx]
    else:
        st = state_at(traj, tg)
        lat, lon, h, v = st.lat, st.lon, st.h, st.v_n
    h_imu = h  # the baro senses the IMU's height (its own lever arm is not modelled)
    if any(timing.lever):
        st = state_at(traj, tg) if idx is None else state_on_samples(traj, idx)
        ant, v = antenna(st, timing.lever)
        lat, lon, h = ant[:, 0], ant[:, 1], ant[:, 2]
    sig_p = np.asarray(model.gnss.pos_sigma_m, float)
    sig_v = np.asarray(model.gnss.vel_sigma_mps, float)
    fault_rng = {id(f): _stream(seed, _UNIT_FAULT + j, 0) for j, f in enumerate(specs)}

    def noisy(sensor: str, sigma: np.ndarray, unit: int, part: int) -> np.ndarray:
        """NED error: white noise (x noise faults) + outliers + step/ramp/spikes."""
        e = np.zeros((m, sigma.size))
        mult = np.ones(m)
        faults = by_sensor.get(sensor, [])
        for f in faults:
            if f.kind == "noise":
                mult[active_mask(f, tg)] *= float(resolve_magnitude(f, model)[0])
        if not ideal:
            e += sigma * _stream(seed, unit, part).standard_normal((m, sigma.size)) * mult[:, None]
        for f in faults:
            mag = resolve_magnitude(f, model)
            if f.kind in ("step", "ramp"):
                e += sampled_offset(f, mag, tg)
            elif f.kind == "spikes":
                on = active_mask(f, tg)
                signs = fault_rng[id(f)].choice([-1.0, 1.0], size=(m, sigma.size))
                e[on] += signs[on] * mag
        return e

    dp = noisy("gnss_pos", sig_p, _UNIT_GNSS, 0)
    dvn = noisy("gnss_vel", sig_v, _UNIT_GNSS, 1)
    if correlated is not None and not ideal:
        streams = tuple(_stream(seed, _UNIT_GNSS, p) for p in _PART_CORRELATED)
        cp, cv = correlated_errors(tg, correlated, streams)
        dp += cp
        dvn += cv
    if not ideal and outlier_rate > 0:
        rng = _stream(seed, _UNIT_GNSS, 2)
        bad = rng.random(m) < outlier_rate
        signs = rng.choice([-1.0, 1.0], size=(m, 6))
        dp[bad] += outlier_size * sig_p * signs[bad, :3]
        dvn[bad] += outlier_size * sig_v * signs[bad, 3:]
    R_M, R_N = radii(lat)
    pos = np.column_stack(
        [
            lat + dp[:, 0] / (R_M + h),  # dlat = dn / (R_M + h)
            lon + dp[:, 1] / ((R_N + h) * np.cos(lat)),  # dlon = de / ((R_N + h) cos lat)
            h - dp[:, 2],  # alt = h - dd
        ]
    )
    vel = v + dvn
    for f in by_sensor.get("gnss_pos", []):
        if f.kind == "stuck":
            pos = hold_frozen(pos, stuck_mask(f, tg))
    for f in by_sensor.get("gnss_vel", []):
        if f.kind == "stuck":
            vel = hold_frozen(vel, stuck_mask(f, tg))
    keep = np.ones(m, bool)
    for a, b in outages:
        keep &= ~((tg >= a) & (tg < b))
    gnss = GnssData(
        t=tg[keep] + timing.latency,
        lat_deg=np.degrees(pos[keep, 0]),
        lon_deg=np.degrees(pos[keep, 1]),
        alt_m=pos[keep, 2],
        v_n=vel[keep],
        sigma_pos=np.tile(sig_p, (int(keep.sum()), 1)),
        sigma_vel=np.tile(sig_v, (int(keep.sum()), 1)),
    )
    if not with_baro or model.baro is None:
        if by_sensor.get("baro"):
            raise ValueError(
                "baro faults given but the flight has no baro (with_baro / model.baro)"
            )
        return gnss, None
    alt = h_imu.copy()
    if not ideal:
        alt += model.baro.bias_sigma_m * _stream(seed, _UNIT_BARO, 0).standard_normal()
    alt += noisy("baro", np.array([model.baro.noise_m]), _UNIT_BARO, 1)[:, 0]
    for f in by_sensor.get("baro", []):
        if f.kind == "stuck":
            alt = hold_frozen(alt, stuck_mask(f, tg))
    return gnss, AirData(t=tg.copy(), baro_alt_m=alt)
