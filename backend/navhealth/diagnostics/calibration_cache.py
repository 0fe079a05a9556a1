"""Calibrated tolerances kept on disk, one file per (model fingerprint, flight profile).

A calibration costs minutes (50 simulated flight-hours), so a flight whose profile the
packaged calibration does not cover gets one calibrated once and reused: ``navhealth calibrate
--cache``, ``navhealth analyze --calibrate``, and the service's calibration job write here;
:func:`navhealth.diagnostics.tolerances.tolerances_for` reads it.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from .profile import FlightProfile


class CalibrationCache:
    """A directory of ``tolerances`` blocks named ``<fingerprint>-<profile key>.json``.

    Parameters
    ----------
    directory : path
        Created on the first :meth:`put`; reading a missing directory finds nothing.
    """

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)

    def path(self, fingerprint: str, profile: FlightProfile) -> Path:
        """Where the calibration of this model and profile is kept."""
        return self.directory / f"{fingerprint}-{profile.key()}.json"

    def get(self, fingerprint: str, profile: FlightProfile) -> dict[str, Any] | None:
        """The cached ``tolerances`` block, or None when there is none (or it is unreadable:
        a damaged file is treated as absent, so the calibration is simply made again)."""
        path = self.path(fingerprint, profile)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) and "sensors" in data else None

    def put(self, fingerprint: str, profile: FlightProfile, block: dict[str, Any]) -> Path:
        """Store a block atomically (written to a temporary file, then renamed into place)."""
        self.directory.mkdir(parents=True, exist_ok=True)
        path = self.path(fingerprint, profile)
        fd, tmp = tempfile.mkstemp(dir=self.directory, prefix=".part-", suffix=".json")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(block, f, indent=1)
                f.write("\n")
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path
