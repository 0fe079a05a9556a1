"""The calibration made on demand for a model and a flight profile, and kept in the cache.

One function for every caller: ``navhealth calibrate --cache``, ``navhealth analyze
--calibrate`` and the service's calibration job all call :func:`calibrate_and_cache`, so a
block calibrated by the CLI and by a worker with the same size and seeds is the same block
(only its ``calibration.seconds``, the wall time, differs).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from navhealth.sensor_model import SensorModel

from .calibration import CALIBRATION_SEED0, calibrate
from .calibration_cache import CalibrationCache
from .profile import CALIBRATION_CLASS, FlightProfile, model_fingerprint


@dataclass(frozen=True)
class CalibrationSize:
    """How much Monte Carlo a calibration runs.

    Attributes
    ----------
    flights : int
        Healthy simulated flights (>= 10; 50 one-hour flights by default).
    flight_s : float
        Length of each [s] (>= 600, the simulator's shortest reference flight).
    seed0 : int
        First seed; flights use ``seed0 .. seed0 + flights - 1``.
    """

    flights: int = 50
    flight_s: float = 3600.0
    seed0: int = CALIBRATION_SEED0

    @property
    def flight_hours(self) -> float:
        return self.flights * self.flight_s / 3600.0


@dataclass(frozen=True)
class CachedCalibration:
    """A calibration kept in the cache: the ``tolerances`` block and where it is."""

    block: dict[str, Any]
    path: Path
    fingerprint: str
    profile: FlightProfile


def can_calibrate(profile: FlightProfile) -> bool:
    """Whether the simulator can fly calibration flights of this flight's profile (its class
    is the calibration flights' one, or unknown) at non-zero rates."""
    cal = profile.calibration_profile()
    return cal.kind == CALIBRATION_CLASS and cal.imu_hz > 0 and cal.gnss_hz > 0


def calibrate_and_cache(
    model: SensorModel,
    profile: FlightProfile,
    *,
    cache: CalibrationCache,
    size: CalibrationSize = CalibrationSize(),
    progress: Callable[[int, int], None] | None = None,
) -> CachedCalibration:
    """Calibrate ``model`` for the calibration profile of a flight of ``profile`` and keep it.

    Parameters
    ----------
    model : SensorModel
        The model flights of this profile are analysed with (truth and filter model).
    profile : FlightProfile
        The flight's profile; its :meth:`~FlightProfile.calibration_profile` is simulated.
    cache : CalibrationCache
        Where analyses find it (keyed by :func:`model_fingerprint` and that profile).
    size : CalibrationSize
        Number and length of the simulated flights, first seed.
    progress : callable, optional
        ``progress(done, total)`` after each simulated flight.

    Returns
    -------
    CachedCalibration

    Raises
    ------
    ValueError
        For a profile the simulator cannot fly or a size below the minimum.
    """
    if not can_calibrate(profile):
        raise ValueError(f"no calibration flights can be simulated for {profile.describe()}")
    cal = profile.calibration_profile()
    block = calibrate(
        model,
        flight_hours=size.flights,
        profile=cal,
        flight_s=size.flight_s,
        seed0=size.seed0,
        progress=progress,
    )
    fp = model_fingerprint(model)
    return CachedCalibration(block, cache.put(fp, cal, block), fp, cal)
