"""Which per-sensor F_S thresholds apply to a flight analysed with a model (ALGORITHMS 7).

Candidates, in order: the model's own ``tolerances`` block (written by
:func:`calibration.calibrate`), a cached calibration for the model and the flight's profile
(:class:`~navhealth.diagnostics.calibration_cache.CalibrationCache`), the packaged calibration
of the model's preset, and the packaged ``mid-grade`` one. The first candidate calibrated for
this model and this flight's profile is used. When none is, the first is used all the same and
the block says so (``applies: false`` and one sentence per departure in ``warnings``), which
the report, the CLI summary and the dashboard show: tolerances are never reused silently.
"""

from __future__ import annotations

import copy
import json
from functools import cache
from pathlib import Path
from typing import Any

from navhealth.sensor_model import SENSORS, SensorModel

from .calibration_cache import CalibrationCache
from .profile import CALIBRATION_CLASS, FlightProfile, model_fingerprint, profile_mismatches

_DIR = Path(__file__).with_name("calibrated")
#: the profile text calibrate() wrote before calibrations recorded ``calibrated_for``
_LEGACY_PROFILE = "reference_flight 1 h maneuvering, 100 Hz IMU, 10 Hz GNSS"


@cache
def _packaged(name: str) -> dict[str, Any] | None:
    path = _DIR / f"{name}.json"
    if not path.is_file():
        return None
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return data


def calibrated_for(block: dict[str, Any]) -> dict[str, Any] | None:
    """The block's record of what it was calibrated for (inferred for pre-record blocks,
    whose profile text names the rates; their model is not known)."""
    rec = block.get("calibrated_for")
    if rec:
        return dict(rec)
    if (block.get("calibration") or {}).get("profile") == _LEGACY_PROFILE:
        return {"imu_hz": 100.0, "gnss_hz": 10.0, "kind": CALIBRATION_CLASS}
    return None


def tolerances_for(
    model: SensorModel,
    profile: FlightProfile | None = None,
    calibrations: CalibrationCache | None = None,
) -> dict[str, Any]:
    """The tolerances block to apply to a flight analysed with ``model``.

    Parameters
    ----------
    model : SensorModel
        The model the filter assumes.
    profile : FlightProfile, optional
        The flight's profile; without it the first candidate is returned unchecked
        (``applies`` None).
    calibrations : CalibrationCache, optional
        Where calibrations made on demand are kept.

    Returns
    -------
    dict
        A copy of the chosen block with ``source`` (where from), ``calibrated_for``,
        ``applies`` (bool, or None when not checked) and ``warnings`` (list of str).
    """
    fp = model_fingerprint(model)
    candidates: list[tuple[dict[str, Any], str]] = []
    own = model.tolerances
    if own and all(s in own.get("sensors", {}) for s in SENSORS):
        candidates.append((own, "model"))
    if calibrations is not None and profile is not None:
        cal = profile.calibration_profile()
        cached = calibrations.get(fp, cal)
        if cached is not None:
            candidates.append((cached, f"cached calibration {calibrations.path(fp, cal)}"))
    name = model.name or ""
    packaged = _packaged(name) if name else None
    if packaged is not None:
        candidates.append((packaged, f"packaged calibration for preset {name}"))
    fallback = _packaged("mid-grade")
    if fallback is None:
        raise RuntimeError("the packaged mid-grade calibration is missing from the installation")
    if packaged is not fallback:
        candidates.append((fallback, "packaged mid-grade calibration"))

    def chosen(block: dict[str, Any], source: str, applies: bool | None, warn: list[str]):
        return dict(
            copy.deepcopy(block),
            source=source,
            calibrated_for=calibrated_for(block),
            applies=applies,
            warnings=warn,
        )

    if profile is None:
        return chosen(*candidates[0], None, [])
    departures = []
    for block, source in candidates:
        found = profile_mismatches(calibrated_for(block), profile, fp)
        if not found:
            return chosen(block, source, True, [])
        departures.append(found)
    block, source = candidates[0]
    warn = [f"tolerances ({source}) not calibrated for this flight: {d}" for d in departures[0]]
    return chosen(block, source, False, warn)
