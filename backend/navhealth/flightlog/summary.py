"""One-line summary of a validated flight log (``navhealth validate`` prints it)."""

from __future__ import annotations

import numpy as np

from .log import FlightLog


def _rate(t: np.ndarray) -> float | None:
    return 1.0 / float(np.median(np.diff(t))) if t.size >= 2 else None


def summarize(log: FlightLog) -> str:
    """``tail, flight, duration; IMU rate x count (kind); GNSS count at rate; air data``.

    Example: ``RA-89001 flight RA-89001-0042: 3599.99 s; IMU 100 Hz x 360000 (increments);
    GNSS 10 Hz x 36000 (sigma columns); air data: baro+TAS; truth: no``.
    """
    m = log.manifest
    g = log.gnss
    g_rate = m.gnss_rate_hz if m.gnss_rate_hz is not None else _rate(g.t)
    g_text = f"GNSS {g_rate:.4g} Hz x {g.t.size}" if g_rate else f"GNSS x {g.t.size}"
    if g.sigma_pos is not None:
        g_text += " (sigma columns)"
    if log.air is None:
        air = "air data: no"
    else:
        air = f"air data: baro{'+TAS' if log.air.tas_mps is not None else ''} x {log.air.t.size}"
    return (
        f"{m.tail} flight {m.flight_id}: {log.duration_s:.6g} s; "
        f"IMU {m.imu_rate_hz:.4g} Hz x {log.imu.t.size} ({m.imu_kind}); {g_text}; {air}; "
        f"truth: {'yes' if log.truth is not None else 'no'}"
    )
