"""GNSS lever arm and receiver latency from an autopilot's parameters, with notes of the source.

ArduPilot (DataFlash ``PARM``): the antenna position ``GPS_POS1_X/Y/Z`` (``GPS1_POS_X/Y/Z``
since 4.6, ``GPS_POS_X/Y/Z`` on old firmware) [m, body FRD] and ``GPS_DELAY_MS`` (or
``GPS1_DELAY_MS``) [ms]; a delay of 0 means "the driver's default", which the log does not
record, so no latency is applied then. PX4 (ULog initial parameters): ``EKF2_GPS_POS_X/Y/Z``
[m, body FRD] and ``EKF2_GPS_DELAY`` [ms]. Values outside the manifest's ranges (±100 m,
0-2 s) are not used and the note says so.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

#: the manifest's limits (flightlog/manifest.py)
MAX_LEVER_M = 100.0
MAX_LATENCY_S = 2.0


class GnssGeometry(NamedTuple):
    """Lever arm [m, body FRD], latency [s] and what was taken from where."""

    lever_arm_m: tuple[float, float, float]
    latency_s: float
    notes: list[str]


def _number(params: Mapping[str, object], name: str) -> float | None:
    v = params.get(name)
    try:
        x = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _lever(
    params: Mapping[str, object], families: Sequence[tuple[str, str, str]], who: str
) -> tuple[tuple[float, float, float], str]:
    for names in families:
        xyz = [_number(params, n) for n in names]
        if all(v is not None for v in xyz):
            # parameters are float32: keep micrometres, not the binary tail
            x, y, z = (round(float(v), 6) for v in xyz)  # type: ignore[arg-type]
            arm = (x, y, z)
            src = f"{who} parameters {'/'.join(names)}"
            if max(abs(a) for a in arm) > MAX_LEVER_M:
                return (0.0, 0.0, 0.0), (
                    f"gnss.lever_arm_m: {src} = {list(arm)} m exceed ±{MAX_LEVER_M:g} m, not used"
                )
            return arm, f"gnss.lever_arm_m = {list(arm)} m (body FRD) from {src}"
    return (0.0, 0.0, 0.0), f"gnss.lever_arm_m = [0, 0, 0] m: the log has no {who} antenna position"


def _latency(params: Mapping[str, object], names: Sequence[str], who: str) -> tuple[float, str]:
    for name in names:
        ms = _number(params, name)
        if ms is None:
            continue
        if ms == 0 and who == "ArduPilot":
            return 0.0, (
                f"gnss.latency_s = 0: {name} = 0 selects the GPS driver's default delay, which "
                "the log does not record"
            )
        s = round(ms, 3) * 1e-3
        if not 0.0 <= s <= MAX_LATENCY_S:
            return (
                0.0,
                f"gnss.latency_s: {who} parameter {name} = {ms:g} ms is out of range, not used",
            )
        return s, f"gnss.latency_s = {s:g} s from {who} parameter {name} = {ms:g} ms"
    return 0.0, f"gnss.latency_s = 0: the log has no {who} GNSS delay parameter"


def ardupilot_gnss(params: Mapping[str, object]) -> GnssGeometry:
    """Lever arm and latency from ArduPilot parameters (``DFReader.params``)."""
    arm, n1 = _lever(
        params,
        [
            ("GPS_POS1_X", "GPS_POS1_Y", "GPS_POS1_Z"),
            ("GPS1_POS_X", "GPS1_POS_Y", "GPS1_POS_Z"),
            ("GPS_POS_X", "GPS_POS_Y", "GPS_POS_Z"),
        ],
        "ArduPilot",
    )
    lat, n2 = _latency(params, ["GPS_DELAY_MS", "GPS1_DELAY_MS"], "ArduPilot")
    return GnssGeometry(arm, lat, [n1, n2])


def px4_gnss(params: Mapping[str, object]) -> GnssGeometry:
    """Lever arm and latency from PX4 parameters (``ULog.initial_parameters``)."""
    arm, n1 = _lever(params, [("EKF2_GPS_POS_X", "EKF2_GPS_POS_Y", "EKF2_GPS_POS_Z")], "PX4")
    lat, n2 = _latency(params, ["EKF2_GPS_DELAY"], "PX4")
    return GnssGeometry(arm, lat, [n1, n2])
