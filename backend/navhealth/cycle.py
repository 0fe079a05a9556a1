"""The unified cycle on one flight: flight log + sensor model -> Report (pure).

Steps 1-3 (forward U-D filtering with channel-wise statistics, the record, backward smoothing)
run here; the per-sensor diagnosis, identification and decisions (steps 4-6) extend the same
report (``sensors``, ``advisories``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navhealth import ALGORITHM_VERSION, __version__
from navhealth.diagnostics.channels import GAMMA2, channel_statistics, eta2
from navhealth.estimation import (
    CHANNELS,
    FilterOptions,
    ForwardRecord,
    SmoothedFlight,
    run_forward,
    smooth,
)
from navhealth.flightlog.log import FlightLog
from navhealth.kinematics.rotations import quat_to_euler
from navhealth.sensor_model import SENSORS, SensorModel

REPORT_SCHEMA = "navhealth.report/1"


@dataclass
class CycleOptions:
    """Settings of the whole cycle, stored in the report."""

    filter: FilterOptions = field(default_factory=FilterOptions)
    window: int = 30
    tolerance_rule: str = "3sigma"


@dataclass
class Report:
    """Result of the unified cycle on one flight."""

    log: FlightLog
    model: SensorModel
    record: ForwardRecord
    smoothed: SmoothedFlight
    channels: dict[str, Any]
    sensors: dict[str, Any]
    glitches: list[dict[str, Any]]
    options: CycleOptions

    def to_json(self) -> dict[str, Any]:
        """The ``navhealth.report/1`` document (../shared/DESIGN.md section 6)."""
        m = self.log.manifest
        return jsonable(
            {
                "schema": REPORT_SCHEMA,
                "tail": m.tail,
                "flight_id": m.flight_id,
                "start_utc": m.start_utc,
                "duration_s": self.log.duration_s,
                "imu_serial": m.imu_serial,
                "gnss_serial": m.gnss_serial,
                "channels": self.channels,
                "sensors": self.sensors,
                "glitches": self.glitches,
                "advisories": [],
                "tolerances": {
                    "gamma2": GAMMA2,
                    "eta2_N": eta2(self.options.window, self.options.tolerance_rule),
                    "N": self.options.window,
                    "rule": self.options.tolerance_rule,
                },
                "model_used": self.model.to_dict(),
                "options": {
                    "filter": {
                        k: (list(v) if isinstance(v, tuple) else v)
                        for k, v in vars(self.options.filter).items()
                    },
                    "states": list(self.record.layout.names),
                },
                "versions": {"navhealth": __version__, "algorithm": ALGORITHM_VERSION},
            }
        )

    def trajectory_rows(self) -> tuple[list[str], np.ndarray]:
        """Smoothed and filtered solution per GNSS epoch (DESIGN section 7 ``--trajectory``)."""
        rec, sm = self.record, self.smoothed
        sel = np.isfinite(rec.t_meas[:, 0])
        cols = ["t", "lat_deg", "lon_deg", "alt_m", "vn", "ve", "vd", "roll_deg", "pitch_deg",
                "heading_deg"]  # fmt: skip

        def block(nav: np.ndarray) -> np.ndarray:
            eul = np.degrees(quat_to_euler(nav[:, 6:10]))
            eul[:, 2] = np.mod(eul[:, 2], 360.0)
            return np.column_stack(
                [np.degrees(nav[:, 0]), np.degrees(nav[:, 1]), nav[:, 2], nav[:, 3:6], eul]
            )

        data = np.column_stack([rec.t[sel], block(sm.nav[sel]), block(rec.nav[sel])])
        return cols + [c + "_f" for c in cols[1:]], data


def _sensor_summary(rec: ForwardRecord, sm: SmoothedFlight) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for s, name in enumerate(SENSORS):
        k = 9 + s
        bs = sm.beta_s[:, k]
        fin = np.isfinite(bs)
        out[name] = {
            "bias_mean": float(np.mean(sm.est[:, s])),
            "beta_S_max": float(np.max(bs[fin])) if fin.any() else None,
            "beta_S_mean": float(np.mean(bs[fin])) if fin.any() else None,
            "testable_fraction": float(np.mean(sm.testable[:, k])),
        }
    return out


def analyze_flight(
    log: FlightLog, model: SensorModel, options: CycleOptions | None = None
) -> Report:
    """Run the unified cycle on one validated flight log.

    Parameters
    ----------
    log : FlightLog
        The flight.
    model : SensorModel
        Sensor model the filter assumes.
    options : CycleOptions, optional
        Filter and diagnosis settings.

    Returns
    -------
    Report
    """
    options = options or CycleOptions()
    rec = run_forward(log, model, options.filter)
    sm = smooth(rec)
    channels: dict[str, Any] = {}
    glitches: list[dict[str, Any]] = []
    for j, name in enumerate(CHANNELS):
        st = channel_statistics(
            rec.t, rec.beta[:, j], N=options.window, rule=options.tolerance_rule
        )
        if st is None:
            continue
        channels[name] = st.to_json()
        glitches += [dict(g, channel=name) for g in st.glitches]
    glitches.sort(key=lambda g: g["t_s"])
    return Report(
        log=log,
        model=model,
        record=rec,
        smoothed=sm,
        channels=channels,
        sensors=_sensor_summary(rec, sm),
        glitches=glitches,
        options=options,
    )


def jsonable(obj: Any) -> Any:
    """A copy of ``obj`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj
