"""Which per-sensor F_S thresholds apply to a model (ALGORITHMS 7).

A model's own ``tolerances`` block (written by :func:`calibration.calibrate`) wins. Otherwise
the packaged calibration for the model's preset name is used, and failing that the ``mid-grade``
calibration, marked as not calibrated for this model.
"""

from __future__ import annotations

import copy
import json
from functools import cache
from pathlib import Path
from typing import Any

from navhealth.sensor_model import SENSORS, SensorModel

_DIR = Path(__file__).with_name("calibrated")


@cache
def _packaged(name: str) -> dict[str, Any] | None:
    path = _DIR / f"{name}.json"
    if not path.is_file():
        return None
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return data


def tolerances_for(model: SensorModel) -> dict[str, Any]:
    """The tolerances block to apply to ``model`` (a copy, with ``source`` saying where from)."""
    own = model.tolerances
    if own and all(s in own.get("sensors", {}) for s in SENSORS):
        return dict(copy.deepcopy(own), source="model")
    name = model.name or ""
    packaged = _packaged(name) if name else None
    if packaged is not None:
        return dict(copy.deepcopy(packaged), source=f"packaged calibration for preset {name}")
    fallback = _packaged("mid-grade")
    if fallback is None:
        raise RuntimeError("the packaged mid-grade calibration is missing from the installation")
    return dict(
        copy.deepcopy(fallback),
        source="mid-grade calibration (not calibrated for this model: run navhealth calibrate)",
    )
