"""KF-GINS text formats (i2Nav-WHU/KF-GINS README "Data format"), as one ZIP (docs/formats.md).

Members are recognised by their column count and values, not by name:

* IMU file, 7 columns: GNSS seconds of week [s], x/y/z angle increments [rad], x/y/z velocity
  increments [m/s], body front-right-down, increments over ``(t[k-1], t[k]]``.
* GNSS position file, 7 columns: seconds of week, latitude [deg], longitude [deg], ellipsoidal
  height [m], position 1-sigma north/east/down [m]; or 13 columns: the same four, then
  velocity north/east/down [m/s], position 1-sigma N/E/D, velocity 1-sigma N/E/D.
* ``truth.nav`` (optional, 11 columns): GNSS week, seconds of week, lat, lon, height,
  v N/E/D, roll, pitch, yaw [deg]. Only its week (for the absolute time) and its first row's
  attitude (as the initial attitude, like KF-GINS's own configured initial state) are used.
* ``options.json`` (optional): ``gps_week``, ``lever_arm_m``, ``tail``, ``flight_id``.

Whitespace or comma separated, ``#``/``%`` comment lines allowed. A 7-column position file
has no velocity: the reader derives it from position differences (central differences,
1-sigma from the position sigmas), said so in ``Manifest.extra``.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from ...kinematics.earth import radii
from .._zipguard import ZIP_ERRORS, ZIP_OR_LIMIT_ERRORS, ZipLimitError, open_zip, read_members
from ..errors import Problem
from ..limits import DEFAULT_LIMITS, Limits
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

FORMAT = "kf-gins.text"
_SPLIT = re.compile(r"[,\s]+")


def _table(text: str, member: str) -> tuple[np.ndarray, list[Problem]]:
    rows: list[list[float]] = []
    probs: list[Problem] = []
    width = None
    for ln, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s[0] in "#%":
            continue
        f = [x for x in _SPLIT.split(s) if x]
        try:
            v = [float(x) for x in f]
        except ValueError:
            probs.append(Problem(member, ln, None, "non-numeric field"))
            if len(probs) >= 20:
                break
            continue
        if width is None:
            width = len(v)
        if len(v) != width:
            probs.append(Problem(member, ln, None, f"{len(v)} columns; the file has {width}"))
            if len(probs) >= 20:
                break
            continue
        rows.append(v)
    if not rows:
        return np.zeros((0, 0)), probs or [Problem(member, None, None, "no data lines")]
    return np.asarray(rows, dtype=np.float64), probs


def _role(a: np.ndarray) -> str | None:
    """Which KF-GINS file a numeric table is, by shape and values."""
    if a.ndim != 2 or a.shape[0] < 2:
        return None
    n = a.shape[1]
    if n == 11 and (np.abs(a[:, 2]) <= 90).all() and (np.abs(a[:, 3]) <= 180).all():
        return "truth"
    if n == 13 and (np.abs(a[:, 1]) <= 90).all() and (a[:, 7:13] > 0).all():
        return "gnss"
    if n == 7:
        geo = (np.abs(a[:, 1]) <= 90).all() and (np.abs(a[:, 2]) <= 180).all()
        if geo and (a[:, 4:7] > 0).all() and float(np.median(np.abs(a[:, 1]))) > 0.1:
            return "gnss"
        if float(np.max(np.abs(a[:, 1:4]))) < 1.0:
            return "imu"
    return None


def _members(
    content: bytes, limits: Limits
) -> tuple[dict[str, tuple[str, np.ndarray]], dict[str, Any], list[Problem]]:
    with open_zip(content, limits) as zf:
        infos = [i for i in zf.infolist() if not i.is_dir()]
        blobs = read_members(zf, infos, limits)  # bounded: size, total and ratio limits
    roles: dict[str, tuple[str, np.ndarray]] = {}
    opts: dict[str, Any] = {}
    probs: list[Problem] = []
    for info in infos:
        blob = blobs.pop(info.filename)
        if blob.lstrip().startswith(b"{"):
            try:
                opts = json.loads(blob.decode("utf-8"))
            except (ValueError, UnicodeDecodeError) as exc:
                probs.append(Problem(info.filename, None, None, f"invalid options JSON ({exc})"))
            continue
        a, pp = _table(blob.decode("utf-8", errors="replace"), info.filename)
        role = _role(a) if not pp else None
        if role is None:
            probs += pp or [
                Problem(info.filename, None, None, "not a KF-GINS IMU, GNSS or truth.nav table")
            ]
        elif role in roles:
            probs.append(Problem(info.filename, None, None, f"a second {role} file"))
        else:
            roles[role] = (info.filename, a)
    return roles, opts, probs


def sniff(head: bytes, path: Path | None) -> bool:
    """A ZIP (without manifest.json) of KF-GINS text tables with an IMU and a GNSS file."""
    if not head.startswith(b"PK"):
        return False
    try:
        with open_zip(path if path is not None else head, DEFAULT_LIMITS) as zf:
            if "manifest.json" in zf.namelist():
                return False
            found = set()
            for info in zf.infolist():
                with zf.open(info) as f:
                    chunk = f.read(8192)
                lines = [ln for ln in chunk.splitlines()[:-1] if ln.strip()]
                lines = [ln for ln in lines if ln.strip()[:1] not in (b"#", b"%")][:20]
                if not lines:
                    continue
                try:
                    a = np.asarray(
                        [[float(x) for x in _SPLIT.split(ln.decode().strip()) if x] for ln in lines]
                    )
                except (ValueError, UnicodeDecodeError):
                    continue
                role = _role(a)
                if role:
                    found.add(role)
    except ZIP_OR_LIMIT_ERRORS:
        return False
    return {"imu", "gnss"} <= found


def read_kfgins(source: Path | bytes, limits: Limits) -> FlightLog:
    """Read a ZIP of KF-GINS text files (raises FlightLogError listing problems)."""
    content, name = load_bytes(source, limits)
    try:
        roles, opts, probs = _members(content, limits)
    except ZipLimitError as exc:
        raise fail([Problem(exc.member, None, None, exc.message)], name) from None
    except ZIP_ERRORS as exc:
        raise fail(
            [Problem(None, None, None, f"not a readable ZIP archive ({exc})")], name
        ) from None
    for role in ("imu", "gnss"):
        if role not in roles:
            probs.append(Problem(None, None, None, f"the archive lacks a KF-GINS {role} file"))
    if probs:
        raise fail(probs, name)
    imu_name, imu = roles["imu"]
    gnss_name, g = roles["gnss"]
    extra: dict[str, Any] = {}
    lat, lon, h = g[:, 1], g[:, 2], g[:, 3]
    if g.shape[1] == 13:
        v_n, sp, sv = g[:, 4:7], g[:, 7:10], g[:, 10:13]
    else:
        sp = g[:, 4:7]
        v_n, sv = _velocity_from_positions(g[:, 0], lat, lon, h, sp)
        extra["gnss_velocity"] = (
            "derived from position differences (the 7-column KF-GINS GNSS file has none); "
            "1-sigma from the position sigmas"
        )
    week = opts.get("gps_week")
    hint = None
    if "truth" in roles:
        tr = roles["truth"][1]
        week = week if week is not None else int(tr[0, 0]) or None
        hint = AttitudeHint(tr[:, 1], tr[:, 8:11], "truth.nav first row (the reference attitude)")
    utc_offset = None
    if week:
        g0 = float(gps_week_to_posix(np.float64(week), np.float64(0.0)))
        utc_offset = g0 - gps_minus_utc(g0 + float(imu[0, 0]))
    lever = opts.get("lever_arm_m", [0.0, 0.0, 0.0])
    parts = Parts(
        fmt=FORMAT,
        source=name,
        content=content,
        imu_member=imu_name,
        t_imu=imu[:, 0],
        imu_kind="increments",
        a=imu[:, 4:7],
        w=imu[:, 1:4],
        gnss_member=gnss_name,
        t_gnss=g[:, 0],
        lat_deg=lat,
        lon_deg=lon,
        alt_m=h,
        v_n=v_n,
        sigma_pos=sp,
        sigma_vel=sv,
        utc_offset=utc_offset,
        time_base="GNSS seconds of week"
        + (f" (week {int(week)})" if week else " (no week given: the file's own clock)"),
        attitude_hint=hint,
        lever_arm_m=(float(lever[0]), float(lever[1]), float(lever[2])),
        tail=opts.get("tail"),
        flight_id=opts.get("flight_id"),
        extra=extra,
    )
    return build_log(parts, limits)


def _velocity_from_positions(
    t: np.ndarray, lat: np.ndarray, lon: np.ndarray, h: np.ndarray, sp: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """NED velocity by central differences of geodetic positions; 1-sigma from the sigmas."""
    n = len(t)
    v = np.zeros((n, 3))
    sv = np.empty((n, 3))
    if n < 2:
        sv[:] = 1.0
        return v, sv
    R_M, R_N = radii(np.radians(lat))
    i_lo = np.clip(np.arange(n) - 1, 0, n - 1)
    i_hi = np.clip(np.arange(n) + 1, 0, n - 1)
    dt = t[i_hi] - t[i_lo]
    dt = np.where(dt > 0, dt, np.nan)
    dlat = np.radians(lat[i_hi] - lat[i_lo])
    dlon = np.radians(lon[i_hi] - lon[i_lo])
    v = np.column_stack(
        [
            dlat * (R_M + h) / dt,
            dlon * (R_N + h) * np.cos(np.radians(lat)) / dt,
            -(h[i_hi] - h[i_lo]) / dt,
        ]
    )
    sv = math.sqrt(2.0) * sp / dt[:, None]
    v = np.where(np.isfinite(v), v, 0.0)
    sv = np.where(np.isfinite(sv) & (sv > 0), sv, 1.0)
    return v, sv
