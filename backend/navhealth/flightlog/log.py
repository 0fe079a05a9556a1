"""In-memory flight log: what every reader produces and every consumer takes.

All times are seconds since ``manifest.start_utc`` (the flight's one clock). The IMU is always
held as increments over ``(t[k-1], t[k]]``: ``dv`` [m/s] and ``dtheta`` [rad] in body FRD;
a rate-form input is converted by the reader (``imu_kind`` keeps what the file held).
Positions are geodetic WGS-84 in degrees and ellipsoidal metres, velocities NED [m/s].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Initial:
    """Initial navigation state from the manifest; attitude may be absent (coarse alignment)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    vn: float = 0.0
    ve: float = 0.0
    vd: float = 0.0
    roll_deg: float | None = None
    pitch_deg: float | None = None
    heading_deg: float | None = None

    @property
    def has_attitude(self) -> bool:
        """True when roll, pitch and heading are all given."""
        return None not in (self.roll_deg, self.pitch_deg, self.heading_deg)


@dataclass(frozen=True)
class Manifest:
    """The ``manifest.json`` member (format v1). Unknown keys are kept in ``extra``."""

    tail: str
    flight_id: str
    start_utc: str
    imu_kind: str  # "increments" | "rates"
    imu_rate_hz: float
    initial: Initial
    imu_serial: str | None = None
    imu_frame: str = "FRD"
    gnss_serial: str | None = None
    gnss_rate_hz: float | None = None
    lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: receiver latency [s]: a fix stamped t is valid at t - gnss_latency_s
    gnss_latency_s: float = 0.0
    aircraft_type: str | None = None
    sensor_model: dict[str, Any] | None = None
    height_reference: str = "ellipsoid"
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ImuData:
    """IMU increments over ``(t[k-1], t[k]]``, body FRD; row 0 covers ``(t0 - 1/rate, t0]``."""

    t: FloatArray  # (N,)
    dv: FloatArray  # (N, 3) m/s
    dtheta: FloatArray  # (N, 3) rad


@dataclass(frozen=True)
class GnssData:
    """GNSS fixes: geodetic position, NED velocity, optional per-fix 1-sigma."""

    t: FloatArray  # (M,)
    lat_deg: FloatArray
    lon_deg: FloatArray
    alt_m: FloatArray
    v_n: FloatArray  # (M, 3)
    sigma_pos: FloatArray | None = None  # (M, 3) m, NED
    sigma_vel: FloatArray | None = None  # (M, 3) m/s, NED


@dataclass(frozen=True)
class AirData:
    """Air data: barometric altitude and, when present, true airspeed."""

    t: FloatArray
    baro_alt_m: FloatArray
    tas_mps: FloatArray | None = None


@dataclass(frozen=True)
class Truth:
    """Simulation truth at IMU epochs; the sensor errors exclude white noise."""

    t: FloatArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    alt_m: FloatArray
    v_n: FloatArray  # (N, 3)
    euler_deg: FloatArray  # (N, 3) roll, pitch, heading
    accel_err: FloatArray  # (N, 3) m/s^2
    gyro_err: FloatArray  # (N, 3) rad/s


@dataclass(frozen=True)
class FlightLog:
    """One flight's recorded data, validated."""

    manifest: Manifest
    imu: ImuData
    gnss: GnssData
    air: AirData | None = None
    truth: Truth | None = None

    @property
    def duration_s(self) -> float:
        """Span of the IMU record [s]."""
        return float(self.imu.t[-1] - self.imu.t[0]) if len(self.imu.t) else 0.0
