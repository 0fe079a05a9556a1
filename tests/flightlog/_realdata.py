"""Locating ../shared/data (the real third-party logs) for the reader tests."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"


def real(rel: str) -> Path:
    """Path of a real data file, or skip the test when ../shared/data is absent."""
    p = DATA / rel
    if not p.is_file():
        pytest.skip(f"{DATA} not present (real data file {rel} missing)")
    return p


def rtklib_zip(tmp: Path, which: str = "drive", *, options: bool = True) -> Path:
    """A ZIP of the rtklibexplorer set with opaque member names (detection by content)."""
    base = "rtklibexplorer-gnss-imu/data/"
    imu, pos, rot = {
        "drive": ("drive_0708/imu_1934.csv", "drive_0708/gnss_1934_sf.pos", [180, 0, 180]),
        "walk": ("walk_0827/imu_1730.csv", "walk_0827/gnss_1730_sf.pos", [180, 0, -90]),
    }[which]
    out = tmp / f"{which}.dat"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.write(real(base + imu), "m1")
        zf.write(real(base + pos), "m2")
        zf.write(real(base + imu + ".tag"), "m3")
        if options:
            zf.writestr("m4", json.dumps({"imu_rotation_deg": rot, "lever_arm_m": [0, 0.05, 0]}))
    return out
