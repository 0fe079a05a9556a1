"""Which per-sensor F_S thresholds apply to a flight analysed with a model (ALGORITHMS 7).

Candidates, in order: the model's own ``tolerances`` block (written by
:func:`calibration.calibrate`), a cached calibration for the model and the flight's profile
(:class:`~navhealth.diagnostics.calibration_cache.CalibrationCache`), the packaged calibration
of the model's preset, and the packaged ``mid-grade`` one. The first candidate calibrated for
this model and this flight's profile is used. When none is, the tolerances of the last
calibrated version are used: the first candidate calibrated for this flight's profile (a tuned
model's prior, found through ``earlier``), else the first candidate; the block says so
(``applies: false`` and one sentence per departure in ``warnings``), which the report, the CLI
summary and the dashboard show: tolerances are never reused silently. :func:`tolerance_source`
is the report's short answer to "judged under which calibration".
"""

from __future__ import annotations

import copy
import json
from collections.abc import Sequence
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
    earlier: Sequence[SensorModel] = (),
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
    earlier : sequence of SensorModel, optional
        The models this flight's unit was judged under before ``model`` (newest first, e.g.
        a tuned model's prior): their cached calibrations for this profile are the "last
        calibrated version" a flight is judged under until ``model`` has its own.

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
        seen: set[str] = set()
        for m in (model, *earlier):
            m_fp = model_fingerprint(m)
            if m_fp in seen:  # an earlier version with the same numbers: the same file
                continue
            seen.add(m_fp)
            cached = calibrations.get(m_fp, cal)
            if cached is not None:
                which = (
                    "cached calibration" if m is model else "cached calibration of an earlier model"
                )
                candidates.append((cached, f"{which} {calibrations.path(m_fp, cal)}"))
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
    # nothing made for this model and profile: the last calibrated version for this profile
    # (only the model departs), so that a tuned model is judged like its prior until its own
    # calibration exists; else the first candidate
    pick = next((i for i, d in enumerate(departures) if _only_model_departs(d)), 0)
    block, source = candidates[pick]
    warn = [f"tolerances ({source}) not calibrated for this flight: {d}" for d in departures[pick]]
    return chosen(block, source, False, warn)


def _only_model_departs(departures: list[str]) -> bool:
    return len(departures) == 1 and departures[0].startswith("the sensor model differs")


def tolerance_source(
    block: dict[str, Any], model: SensorModel, profile: FlightProfile | None
) -> dict[str, Any]:
    """Which calibration a flight was judged under: the report's ``tolerances.source``.

    Parameters
    ----------
    block : dict
        What :func:`tolerances_for` returned for the flight.
    model : SensorModel
        The model the flight was analysed with.
    profile : FlightProfile or None
        The flight's profile.

    Returns
    -------
    dict
        ``model_fingerprint`` (of the model the thresholds were calibrated for; None when the
        block does not record it), ``profile`` (the key of the profile they were calibrated
        for), ``flight_model_fingerprint`` and ``flight_profile`` (what a calibration for
        this flight is keyed by), ``calibrated`` (True when made for this model and profile)
        and ``note`` (one sentence).
    """
    rec = block.get("calibrated_for") or {}
    fp_used = rec.get("model_fingerprint")
    fp_flight = model_fingerprint(model)
    cal_key = FlightProfile.from_json(rec).key() if rec else None
    flight_key = profile.calibration_profile().key() if profile is not None else None
    calibrated = block.get("applies") is True
    if calibrated:
        note = f"tolerances calibrated for this model and profile ({block.get('source')})"
    elif fp_used is not None and fp_used != fp_flight and cal_key == flight_key:
        note = (
            f"judged under the tolerances of the last calibrated model {fp_used} for this"
            f" profile ({block.get('source')}) until model {fp_flight} has its own"
        )
    else:
        note = (
            "no tolerances calibrated for this model and profile;"
            f" judged under {block.get('source')}"
        )
    return {
        "model_fingerprint": fp_used,
        "profile": cal_key,
        "flight_model_fingerprint": fp_flight,
        "flight_profile": flight_key,
        "calibrated": calibrated,
        "note": note,
    }
