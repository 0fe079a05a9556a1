"""What a calibration of tolerances was made for, and what a flight is: the flight profile.

The F_S thresholds are quantiles of a statistic whose law depends on the sensor model and on
the data's timing: the GNSS rate sets how many fixes the smoother has per window, the IMU rate
the noise per epoch, and the trajectory class how well each sensor is observed (a calibration
at 10 Hz GNSS, applied to a 1 Hz flight, failed 2 units in 10 healthy flights). A calibration
therefore records its :class:`FlightProfile` and the model's :func:`model_fingerprint`, and a
flight is judged with tolerances only when both agree (:func:`profile_mismatches`).

Flight length is not part of the key: the thresholds are set per flight-hour (a flight of h
hours is held to the per-hour budget by ``1 - (1 - p)^h``) and the statistic is windowed.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from navhealth.sensor_model import SensorModel

if TYPE_CHECKING:  # the profile module serves the CLI's start-up: no reader imports here
    from navhealth.flightlog import FlightLog

#: rates within this fraction of each other count as the same (10 Hz logs stamp 9.9-10.1 Hz)
RATE_RTOL = 0.1
#: the trajectory class of the simulated calibration flights (simulation.reference_flight)
CALIBRATION_CLASS = "maneuvering"


@dataclass(frozen=True)
class FlightProfile:
    """The timing and trajectory class a flight has, or a calibration was made for.

    Attributes
    ----------
    imu_hz, gnss_hz : float
        Sample rates [Hz] (GNSS 0 when the flight has no fixes).
    kind : str
        Trajectory class (``maneuvering`` for the calibration flights); ``unknown`` for a log
        that does not say, in which case only the rates are compared.
    """

    imu_hz: float
    gnss_hz: float
    kind: str = "unknown"

    def key(self) -> str:
        """File-name-safe key: ``imu100-gnss10-maneuvering`` (rates to two significant
        digits, so that 9.98 Hz and 10.02 Hz stamps find the same calibration)."""
        return f"imu{_rate(self.imu_hz)}-gnss{_rate(self.gnss_hz)}-{self.kind}"

    def calibration_profile(self) -> FlightProfile:
        """The profile a calibration for this flight simulates: its nominal rates, and the
        calibration flights' class when the flight's own is unknown."""
        kind = CALIBRATION_CLASS if self.kind == "unknown" else self.kind
        return FlightProfile(float(_rate(self.imu_hz)), float(_rate(self.gnss_hz)), kind)

    def describe(self) -> str:
        """``100 Hz IMU, 10 Hz GNSS, maneuvering``."""
        return f"{_rate(self.imu_hz)} Hz IMU, {_rate(self.gnss_hz)} Hz GNSS, {self.kind}"

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> FlightProfile:
        return cls(float(data["imu_hz"]), float(data["gnss_hz"]), str(data.get("kind", "unknown")))

    @classmethod
    def of_log(cls, log: FlightLog) -> FlightProfile:
        """The profile of a recorded flight, its rates measured from its time stamps.

        The rates come from the median sample interval, not from the manifest, so that a log
        whose manifest states a rate it was not recorded at is judged by what it holds.
        """
        kind = str(log.manifest.extra.get("profile", "unknown") or "unknown")
        return cls(_median_rate(log.imu.t), _median_rate(log.gnss.t), kind)


def _rate(hz: float) -> str:
    return f"{float(f'{float(hz):.2g}'):g}"


def _median_rate(t: np.ndarray) -> float:
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return 0.0
    dt = np.diff(t)
    dt = dt[dt > 0]
    return 0.0 if dt.size == 0 else float(1.0 / np.median(dt))


def model_fingerprint(model: SensorModel) -> str:
    """Hash of the model's error parameters (not its name, tolerances or identification).

    Two models with the same numbers get the same fingerprint on any machine: the JSON of the
    parameters, keys sorted, floats in their shortest exact repr.
    """
    d = model.to_dict()
    numbers = {k: d.get(k) for k in ("accel", "gyro", "gnss", "baro")}
    text = json.dumps(numbers, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _same_rate(a: float, b: float) -> bool:
    if a <= 0.0 or b <= 0.0:
        return a == b
    return abs(a - b) <= RATE_RTOL * max(a, b)


def profile_mismatches(
    calibrated_for: dict[str, Any] | None, flight: FlightProfile, fingerprint: str
) -> list[str]:
    """How a flight (and the model it is analysed with) departs from a calibration's record.

    Parameters
    ----------
    calibrated_for : dict or None
        The calibration's ``calibrated_for`` block (``imu_hz``, ``gnss_hz``, ``kind``,
        ``model_fingerprint``); None for a calibration that does not record it.
    flight : FlightProfile
        The flight's profile.
    fingerprint : str
        :func:`model_fingerprint` of the model the flight is analysed with.

    Returns
    -------
    list of str
        One sentence per departure; empty when the calibration applies.
    """
    if not calibrated_for:
        return ["the tolerances do not record the profile and model they were calibrated for"]
    cal = FlightProfile.from_json(calibrated_for)
    out = []
    if not _same_rate(cal.gnss_hz, flight.gnss_hz):
        out.append(
            f"GNSS at {_rate(flight.gnss_hz)} Hz; tolerances calibrated at {_rate(cal.gnss_hz)} Hz"
        )
    if not _same_rate(cal.imu_hz, flight.imu_hz):
        out.append(
            f"IMU at {_rate(flight.imu_hz)} Hz; tolerances calibrated at {_rate(cal.imu_hz)} Hz"
        )
    if flight.kind != "unknown" and flight.kind != cal.kind:
        out.append(f"a {flight.kind} flight; tolerances calibrated on {cal.kind} flights")
    fp = calibrated_for.get("model_fingerprint")
    if fp is None:
        out.append("the tolerances do not record the sensor model they were calibrated for")
    elif fp != fingerprint:
        out.append(
            "the sensor model differs from the one the tolerances were calibrated for"
            f" ({fingerprint} vs {fp}: a tuned or edited model needs its own calibration)"
        )
    return out
