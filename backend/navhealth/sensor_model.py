"""Sensor error models (``navhealth.sensor-model/1``) and the built-in presets.

SI units: accelerometer ``bias_sigma`` m/s^2 and ``noise_density`` m/s^2/sqrt(Hz); gyro
``bias_sigma`` rad/s and ``noise_density`` rad/s/sqrt(Hz); ``tau_s`` is the first-order
Gauss-Markov correlation time (alpha = 1/tau). See ../shared/DESIGN.md section 5.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, ValidationError

SCHEMA = "navhealth.sensor-model/1"
AXES = ("x", "y", "z")
SENSORS = ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")


class AxisModel(BaseModel):
    """Error model of one accelerometer or gyro axis."""

    model_config = ConfigDict(extra="allow")

    bias_sigma: PositiveFloat
    tau_s: PositiveFloat
    noise_density: PositiveFloat
    turn_on_bias_sigma: float | None = Field(default=None, ge=0)
    scale_factor_sigma: float | None = Field(default=None, ge=0)


class TriadModel(BaseModel):
    """Three axes of one instrument triad."""

    model_config = ConfigDict(extra="forbid")

    x: AxisModel
    y: AxisModel
    z: AxisModel


class GnssModel(BaseModel):
    """GNSS output noise, NED 1-sigma."""

    model_config = ConfigDict(extra="allow")

    pos_sigma_m: tuple[PositiveFloat, PositiveFloat, PositiveFloat]
    vel_sigma_mps: tuple[PositiveFloat, PositiveFloat, PositiveFloat]


class BaroModel(BaseModel):
    """Barometric altitude: Gauss-Markov/constant bias and white noise."""

    model_config = ConfigDict(extra="allow")

    bias_sigma_m: PositiveFloat
    noise_m: PositiveFloat
    tau_s: PositiveFloat | None = None


class SensorModel(BaseModel):
    """A complete sensor model; unknown top-level keys are kept (contracts grow by adding)."""

    model_config = ConfigDict(extra="allow")

    schema_: str = Field(default=SCHEMA, alias="schema")
    name: str | None = None
    accel: TriadModel
    gyro: TriadModel
    gnss: GnssModel
    baro: BaroModel | None = None
    tolerances: dict[str, Any] | None = None
    identified: dict[str, Any] | None = None
    provenance: dict[str, Any] | None = None

    def axis(self, sensor: str) -> AxisModel:
        """Axis model by sensor name (``accel_x`` ... ``gyro_z``)."""
        kind, ax = sensor.split("_")
        triad = self.accel if kind == "accel" else self.gyro
        return getattr(triad, ax)

    def with_taus(self, taus: Mapping[str, float]) -> SensorModel:
        """A copy with the named sensors' ``tau_s`` replaced (``{"gyro_x": 1000.0}``)."""
        new = self.model_copy(deep=True)
        for sensor, tau in taus.items():
            new.axis(sensor).tau_s = float(tau)
        return new

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with the contract's key names."""
        return self.model_dump(by_alias=True, exclude_none=True, mode="json")


def _triad(bias_sigma: float, tau_s: float, noise_density: float) -> dict[str, Any]:
    axis = {"bias_sigma": bias_sigma, "tau_s": tau_s, "noise_density": noise_density}
    return {a: dict(axis) for a in AXES}


#: Built-in presets, SI units. ``mid-grade`` is the contract default (DESIGN section 5).
PRESETS: dict[str, dict[str, Any]] = {
    "mid-grade": {
        "schema": SCHEMA,
        "name": "mid-grade",
        "accel": _triad(1e-3, 300.0, 1e-3),
        "gyro": _triad(4.8e-7, 300.0, 1.45e-6),
        "gnss": {"pos_sigma_m": [1.5, 1.5, 3.0], "vel_sigma_mps": [0.05, 0.05, 0.08]},
        "baro": {"bias_sigma_m": 10.0, "noise_m": 1.0},
    },
    # Grade presets: typical datasheet figures, not certified values (sources: docs/presets.md).
    # consumer MEMS (MPU-6000 / ICM-20689 / BMI088 class, as in hobby autopilots, phones)
    "mems-consumer": {
        "schema": SCHEMA,
        "name": "mems-consumer",
        "accel": _triad(0.1, 100.0, 2.0e-3),  # ~10 mg residual bias, ~200 ug/rtHz
        "gyro": _triad(5.0e-3, 100.0, 1.75e-4),  # ~0.3 deg/s residual bias, 0.01 deg/s/rtHz
        "gnss": {"pos_sigma_m": [2.5, 2.5, 5.0], "vel_sigma_mps": [0.1, 0.1, 0.2]},
        "baro": {"bias_sigma_m": 10.0, "noise_m": 0.5},
    },
    # consumer MEMS tuned on a real car drive (rtklibexplorer drive_0708, single-point GNSS
    # with 10/30/60 s outages; checked on the held-out walk): docs/validation-real.md
    "mems-consumer-tuned": {
        "schema": SCHEMA,
        "name": "mems-consumer-tuned",
        "accel": _triad(0.1, 100.0, 2.0e-3),
        "gyro": _triad(1.0e-3, 100.0, 1.75e-4),  # residual gyro bias ~0.06 deg/s
        "gnss": {"pos_sigma_m": [2.5, 2.5, 5.0], "vel_sigma_mps": [0.1, 0.1, 0.2]},
        "baro": {"bias_sigma_m": 10.0, "noise_m": 0.5},
    },
    # industrial MEMS (ADIS16470 / Xsens MTi-600 class)
    "mems-industrial": {
        "schema": SCHEMA,
        "name": "mems-industrial",
        "accel": _triad(1.5e-2, 300.0, 6.2e-4),  # ~1.5 mg residual bias, VRW 0.037 m/s/rth
        "gyro": _triad(5.0e-5, 300.0, 1.0e-4),  # ~10 deg/h bias, ARW 0.34 deg/rth
        "gnss": {"pos_sigma_m": [1.5, 1.5, 3.0], "vel_sigma_mps": [0.05, 0.05, 0.1]},
        "baro": {"bias_sigma_m": 10.0, "noise_m": 0.5},
    },
    # tactical grade (Honeywell HG1700 / Northrop Grumman LN-200 class)
    "tactical": {
        "schema": SCHEMA,
        "name": "tactical",
        "accel": _triad(1.0e-2, 3600.0, 8.3e-4),  # 1 mg bias, VRW 0.05 m/s/rth
        "gyro": _triad(4.85e-6, 3600.0, 2.9e-5),  # 1 deg/h bias, ARW 0.1 deg/rth
        "gnss": {"pos_sigma_m": [1.5, 1.5, 3.0], "vel_sigma_mps": [0.05, 0.05, 0.08]},
        "baro": {"bias_sigma_m": 10.0, "noise_m": 1.0},
    },
    # navigation grade (Honeywell HG9900 class, ~1 nmi/h free inertial)
    "navigation": {
        "schema": SCHEMA,
        "name": "navigation",
        "accel": _triad(2.45e-4, 3600.0, 1.0e-4),  # 25 ug bias, ~10 ug/rtHz
        "gyro": _triad(1.45e-8, 3600.0, 5.8e-7),  # 0.003 deg/h bias, ARW 0.002 deg/rth
        "gnss": {"pos_sigma_m": [1.5, 1.5, 3.0], "vel_sigma_mps": [0.05, 0.05, 0.08]},
        "baro": {"bias_sigma_m": 10.0, "noise_m": 1.0},
    },
}

DEFAULT_PRESET = "mid-grade"


def preset(name: str = DEFAULT_PRESET) -> SensorModel:
    """A built-in sensor model by name (a fresh copy)."""
    if name not in PRESETS:
        raise ValueError(
            f"unknown sensor-model preset {name!r}; known: {', '.join(sorted(PRESETS))}"
        )
    return SensorModel.model_validate(copy.deepcopy(PRESETS[name]))


def default_model() -> SensorModel:
    """The contract's default sensor model, preset ``mid-grade``."""
    return preset(DEFAULT_PRESET)


def parse_model(data: dict[str, Any], *, where: str = "sensor model") -> SensorModel:
    """Validate a sensor-model dict, raising ``ValueError`` that lists every problem and its key."""
    if data.get("schema", SCHEMA) != SCHEMA:
        raise ValueError(f"{where}: schema must be {SCHEMA!r}, got {data.get('schema')!r}")
    try:
        return SensorModel.model_validate(data)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors()
        )
        raise ValueError(f"{where}: {problems}") from None


def load_model(spec: str | Path) -> SensorModel:
    """Sensor model from a JSON file path or a preset name."""
    if isinstance(spec, str) and spec in PRESETS:
        return preset(spec)
    path = Path(spec)
    if not path.is_file():
        raise ValueError(
            f"sensor model {str(spec)!r} is neither a preset "
            f"({', '.join(sorted(PRESETS))}) nor a file"
        )
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable JSON sensor model ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a sensor model must be a JSON object")
    return parse_model(data, where=str(path))
