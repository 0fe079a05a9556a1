"""ArduPilot DataFlash (``.BIN``) reader, via pymavlink's DFReader (docs/formats.md).

Both layouts: the 2014 one (``IMU.TimeMS`` ms since boot, ``GPS.T`` boot ms, ``GPS.TimeMS`` +
``Week`` GPS time) and the current one (``TimeUS`` us since boot, ``GPS.GMS`` + ``GWk``,
``GPA`` accuracies, ``IMU.I`` instance). IMU: ``GyrX/Y/Z`` [rad/s], ``AccX/Y/Z`` [m/s^2],
body FRD, instantaneous samples (rates -> increments by the trapezoid rule); first IMU only.
GNSS: fixes with ``Status`` >= 3; NED velocity from ground speed + course + ``VZ`` (down
positive); ``Alt`` is above mean sea level (height reference ``msl+unknown-constant``);
1-sigma from ``GPA`` (HAcc, VAcc, SAcc) when the log has it. ``BARO.Alt`` is altitude
relative to the arming point [m]. Clock: boot time mapped to UTC through the GPS week/time
of the fixes. Initial attitude: ``ATT`` (the autopilot's estimate) at the first IMU sample.
GNSS lever arm and latency from the ``PARM`` messages (:mod:`._gnss_params`).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from ..errors import Problem
from ..limits import Limits
from ..log import FlightLog
from ._common import (
    AttitudeHint,
    Parts,
    build_log,
    fail,
    gps_minus_utc,
    gps_week_to_posix,
    load_bytes,
)
from ._gnss_params import ardupilot_gnss
from ._quiet import output_to_debug_log

log = logging.getLogger(__name__)
FORMAT = "ardupilot.dataflash"
HEAD = b"\xa3\x95\x80"  # message header + the FMT message type that opens every log

_TYPES = ["IMU", "GPS", "GPA", "BARO", "ATT", "MSG", "ERR"]


def sniff(head: bytes, path: Path | None) -> bool:
    """A DataFlash log starts with 0xA3 0x95 and the FMT message (type 128)."""
    return head.startswith(HEAD)


def _time_s(m: object) -> float | None:
    us = getattr(m, "TimeUS", None)
    if us is not None:
        return float(us) * 1e-6
    ms = getattr(m, "TimeMS", None)
    return None if ms is None else float(ms) * 1e-3


def read_dataflash(source: Path | bytes, limits: Limits) -> FlightLog:
    """Read an ArduPilot DataFlash log (raises FlightLogError listing problems)."""
    content, name = load_bytes(source, limits)
    member = Path(name).name if name else "upload.BIN"
    try:
        from pymavlink import DFReader
    except ImportError:  # pragma: no cover - dependency declared in pyproject
        raise fail(
            [Problem(member, None, None, "reading DataFlash needs pymavlink")], name
        ) from None
    if not content.startswith(HEAD):
        raise fail([Problem(member, None, None, "not a DataFlash log (bad head bytes)")], name)
    tmp = None
    r = None
    try:
        if isinstance(source, bytes):
            fd, tmp = tempfile.mkstemp(suffix=".BIN")
            with os.fdopen(fd, "wb") as f:
                f.write(content)
            path = tmp
        else:
            path = str(source)
        imu: list[tuple[float, float, float, float, float, float, float]] = []
        gps: list[tuple[float, ...]] = []
        gpa: dict[float, tuple[float, float, float]] = {}
        baro: list[tuple[float, float]] = []
        att: list[tuple[float, float, float, float]] = []
        msgs: list[str] = []
        errs: list[tuple[float | None, int, int]] = []
        new_gps = None
        params: dict[str, object] = {}
        # pymavlink's Cython indexer prints damage reports from C, past any redirect; the
        # Python indexer (about 10 % slower overall) prints them where the redirect catches them
        os.environ["PYMAVLINK_FAST_INDEX"] = "0"
        with output_to_debug_log(log, "pymavlink"):
            r = DFReader.DFReader_binary(path, zero_time_base=False)
            while True:
                m = r.recv_match(type=_TYPES)
                if m is None:
                    break
                typ = m.get_type()
                if typ == "IMU":
                    if getattr(m, "I", 0) != 0:
                        continue
                    t = _time_s(m)
                    if t is not None:
                        imu.append((t, m.AccX, m.AccY, m.AccZ, m.GyrX, m.GyrY, m.GyrZ))
                elif typ == "GPS":
                    if getattr(m, "I", 0) != 0:
                        continue
                    if hasattr(m, "GMS"):  # current layout
                        new_gps = True
                        t, week, tow = float(m.TimeUS) * 1e-6, m.GWk, m.GMS * 1e-3
                    else:  # 2014 layout: T = boot ms, TimeMS = GPS ms of week
                        new_gps = False
                        t, week, tow = float(m.T) * 1e-3, m.Week, m.TimeMS * 1e-3
                    gps.append(
                        (
                            t,
                            m.Status,
                            week,
                            tow,
                            m.Lat,
                            m.Lng,
                            m.Alt,
                            m.Spd,
                            m.GCrs,
                            m.VZ,
                            m.NSats,
                            getattr(m, "HDop", math.nan),
                        )
                    )
                elif typ == "GPA":
                    if getattr(m, "I", 0) == 0:
                        gpa[float(m.TimeUS) * 1e-6] = (m.HAcc, m.VAcc, m.SAcc)
                elif typ == "BARO":
                    if getattr(m, "I", 0) == 0:
                        t = _time_s(m)
                        if t is not None:
                            baro.append((t, m.Alt))
                elif typ == "ATT":
                    t = _time_s(m)
                    if t is not None:
                        att.append((t, m.Roll, m.Pitch, m.Yaw))
                elif typ == "MSG":
                    if len(msgs) < 20:
                        msgs.append(str(m.Message))
                elif typ == "ERR":
                    errs.append((_time_s(m), int(m.Subsys), int(m.ECode)))
            params = dict(getattr(r, "params", {}) or {})  # DFReader keeps every PARM
    except Exception as exc:  # DFReader raises assorted errors on damaged files
        raise fail(
            [Problem(member, None, None, f"damaged DataFlash log, cannot parse: {exc!s:.200}")],
            name,
        ) from None
    finally:
        if r is not None:
            with contextlib.suppress(Exception):
                r.close()
                if getattr(r, "filehandle", None) is not None:
                    r.filehandle.close()
        if tmp is not None:
            os.unlink(tmp)

    probs: list[Problem] = []
    extra: dict[str, object] = {}
    vehicle = next((s.split()[0] for s in msgs if s.startswith("Ardu")), None)
    if vehicle:
        extra["firmware"] = next(s for s in msgs if s.startswith("Ardu"))
    if errs:
        extra["err_events"] = len(errs)
    if not imu:
        probs.append(Problem(f"{member}:IMU", None, None, "the log lacks IMU messages"))
    if not gps:
        probs.append(Problem(f"{member}:GPS", None, None, "the log lacks GPS messages"))
    if probs:
        raise fail(probs, name)

    im = np.asarray(imu, dtype=np.float64)
    g = np.asarray(gps, dtype=np.float64)
    ok = g[:, 1] >= 3
    crs = np.radians(g[:, 8])
    v_n = np.column_stack([g[:, 7] * np.cos(crs), g[:, 7] * np.sin(crs), g[:, 9]])
    sigp = sigv = None
    if new_gps and gpa:
        acc = np.array([gpa.get(float(t), (np.nan, np.nan, np.nan)) for t in g[:, 0]])
        if np.isfinite(acc[ok]).all() and (acc[ok] > 0).all():
            h = acc[:, 0] / math.sqrt(2)
            sigp = np.column_stack([h, h, acc[:, 1]])
            sigv = np.column_stack([acc[:, 2]] * 3)
            extra["gnss_sigma_source"] = "GPA HAcc/VAcc/SAcc"
    if sigp is None:
        # No accuracy message (the 2014 layout): position from HDOP with a 2.5 m range error
        # (floor 1.5 m horizontal, vertical 1.5 x horizontal), and 0.5 m/s for a velocity built
        # from ground speed, course and climb rate at 5 Hz - measured against the autopilot's
        # own EKF on 181.BIN it is off by 0.5-0.8 m/s RMS before any fault.
        hdop = np.where(np.isfinite(g[:, 11]) & (g[:, 11] > 0), g[:, 11], 2.0)
        h = np.maximum(2.5 * hdop / math.sqrt(2), 1.5)
        sigp = np.column_stack([h, h, 1.5 * h])
        sigv = np.full((len(g), 3), 0.5)
        extra["gnss_sigma_source"] = (
            "HDOP x 2.5 m (floor 1.5 m), velocity 0.5 m/s (speed/course, no accuracy message)"
        )
    utc_offset = None
    valid_time = ok & (g[:, 2] > 0)
    if valid_time.any():
        gpst = gps_week_to_posix(g[valid_time, 2], g[valid_time, 3])
        off = float(np.median(gpst - g[valid_time, 0]))
        utc_offset = off - gps_minus_utc(off + float(im[0, 0]))
    hint = None
    if att:
        at = np.asarray(att, dtype=np.float64)
        hint = AttitudeHint(at[:, 0], at[:, 1:4], "ATT message (the autopilot's own estimate)")
    b = np.asarray(baro, dtype=np.float64) if baro else None
    if b is not None and ok.any():
        # BARO.Alt is relative to the arming point: put it on the GNSS (MSL) datum by the
        # first fix's altitude, so its remaining offset is a small baro bias
        j = int(np.flatnonzero(ok)[0])
        b = b.copy()
        b[:, 1] += g[j, 6] - float(np.interp(g[j, 0], b[:, 0], b[:, 1]))
        extra["baro_datum"] = "BARO.Alt + (GPS Alt - BARO.Alt) at the first fix"
    geo = ardupilot_gnss(params)
    parts = Parts(
        fmt=FORMAT,
        source=name,
        content=content,
        imu_member=f"{member}:IMU",
        t_imu=im[:, 0],
        imu_kind="rates",
        a=im[:, 1:4],
        w=im[:, 4:7],
        gnss_member=f"{member}:GPS",
        t_gnss=g[:, 0],
        lat_deg=g[:, 4],
        lon_deg=g[:, 5],
        alt_m=g[:, 6],
        v_n=v_n,
        gnss_ok=ok,
        sigma_pos=sigp,
        sigma_vel=sigv,
        t_air=None if b is None else b[:, 0],
        baro_alt_m=None if b is None else b[:, 1],
        utc_offset=utc_offset,
        time_base=(
            "DataFlash boot clock ("
            + ("TimeUS" if new_gps else "TimeMS / GPS.T")
            + ") mapped to GPS time by the fixes' week + time of week, then UTC"
        ),
        height_reference="msl+unknown-constant",
        lever_arm_m=geo.lever_arm_m,
        gnss_latency_s=geo.latency_s,
        source_notes=geo.notes,
        attitude_hint=hint,
        heading_from_course=vehicle == "ArduPlane",
        aircraft_type={"ArduPlane": "fixed-wing", "ArduCopter": "multirotor"}.get(vehicle or ""),
        extra=extra,
    )
    return build_log(parts, limits)
