"""RTKLIB solution ``.pos`` + raw IMU CSV + RTKLIB time-tag file, as one ZIP (docs/formats.md).

Members are recognised by content, not by name: the ``.pos`` text (lines starting ``%``, a
``GPST`` header), the time-tag file (starts ``TIMETAG``), the IMU CSV (7 numeric columns, no
header: acc x/y/z [g], gyro x/y/z [deg/s], counter [ms]) and an optional ``options.json``:

    {"imu_rotation_deg": [roll, pitch, yaw],   # sensor -> body FRD (ZYX), default see below
     "lever_arm_m": [x, y, z],                 # GNSS antenna in body FRD [m]
     "imu_time_offset_s": 0.0,                 # added to the IMU times
     "height_reference": "msl+unknown-constant" | "ellipsoid",
     "tail": "...", "flight_id": "..."}

IMU time = tag start (GPST) + counter stretched linearly onto the tag's tick span (the
recorder's own mapping). First and last CSV lines are partial and skipped; rows repeating the
previous sample exactly are dropped (sensor polled faster than it updates). Without
``imu_rotation_deg`` the sensor axes are taken as FLU when its z axis reads +g at rest (a
180 deg roll makes them FRD), else as FRD. ``.pos`` velocity is north/east/up -> NED;
heights are taken as mean-sea-level unless options say otherwise; ``sdn/sde/sdu`` and
``sdvn/sdve/sdvu`` are the 1-sigma columns. Q = 1 (fixed), 2 (float), 4 (DGPS), 5 (single)
are usable; others are dropped.
"""

from __future__ import annotations

import io
import json
import struct
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .._zipguard import ZIP_ERRORS, ZIP_OR_LIMIT_ERRORS, ZipLimitError, open_zip, read_members
from ..errors import Problem
from ..limits import DEFAULT_LIMITS, Limits
from ..log import FlightLog
from ._common import Parts, build_log, fail, gps_minus_utc, load_bytes, rotation_rpy_deg

FORMAT = "rtklib.pos+imu"
G0 = 9.80665
TAG_MAGIC = b"TIMETAG"
_USABLE_Q = (1, 2, 4, 5)


def _is_pos(head: bytes) -> bool:
    return head.startswith(b"%") and b"GPST" in head[:4096] and b"latitude" in head[:4096]


def _classify(zf: zipfile.ZipFile) -> dict[str, str]:
    """Map role -> member name by content ("pos", "tag", "imu", "options")."""
    roles: dict[str, str] = {}
    for info in zf.infolist():
        if info.is_dir():
            continue
        with zf.open(info) as f:
            head = f.read(4096)
        if head.startswith(TAG_MAGIC):
            roles.setdefault("tag", info.filename)
        elif _is_pos(head):
            roles.setdefault("pos", info.filename)
        elif head.lstrip().startswith(b"{"):
            roles.setdefault("options", info.filename)
        else:
            lines = head.splitlines()[1:4]
            if lines and all(len(ln.split(b",")) == 7 for ln in lines):
                roles.setdefault("imu", info.filename)
    return roles


def sniff(head: bytes, path: Path | None) -> bool:
    """A ZIP (without manifest.json) holding a .pos solution and a TIMETAG file."""
    if not head.startswith(b"PK"):
        return False
    try:
        with open_zip(path if path is not None else head, DEFAULT_LIMITS) as zf:
            if "manifest.json" in zf.namelist():
                return False
            roles = _classify(zf)
    except ZIP_OR_LIMIT_ERRORS:
        return False
    return "pos" in roles and "tag" in roles


def parse_pos(text: str, member: str) -> tuple[dict[str, np.ndarray], list[Problem]]:
    """RTKLIB ``.pos`` (GPST date/time, lat/lon/height, Q, ns, sd*, age, ratio, vn/ve/vu, sdv*)."""
    probs: list[Problem] = []
    rows: list[list[float]] = []
    lines: list[int] = []
    for ln, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("%"):
            continue
        f = s.split()
        if len(f) < 15:
            probs.append(Problem(member, ln, None, f"{len(f)} fields; a solution line has >= 15"))
            continue
        try:
            y, mo, d = (int(x) for x in f[0].split("/"))
            hh, mm, ss = f[1].split(":")
            import calendar

            tsec = calendar.timegm((y, mo, d, int(hh), int(mm), 0)) + float(ss)
            vals = [float(x) for x in f[2:]]
        except ValueError as exc:
            probs.append(Problem(member, ln, None, f"unparseable solution line ({exc})"))
            continue
        rows.append([tsec, *vals[:21], *([np.nan] * max(0, 21 - len(vals)))])
        lines.append(ln)
        if len(probs) > 50:
            break
    if not rows:
        probs.append(Problem(member, None, None, "no solution lines"))
        return {}, probs
    a = np.asarray(rows, dtype=np.float64)
    out = {
        "t": a[:, 0],
        "lat": a[:, 1],
        "lon": a[:, 2],
        "h": a[:, 3],
        "q": a[:, 4],
        "sd": a[:, 6:9],
        "v": a[:, 14:17],
        "sdv": a[:, 17:20],
        "line": np.asarray(lines),
    }
    return out, probs


def parse_tag(blob: bytes, member: str) -> tuple[float, np.ndarray] | Problem:
    """RTKLIB TIMETAG file: (start GPST calendar seconds, (K, 2) uint32 tick ms / byte offset)."""
    if len(blob) < 76 or not blob.startswith(TAG_MAGIC):
        return Problem(member, None, None, "not an RTKLIB time-tag file (too short or no TIMETAG)")
    _tick_f, t_int = struct.unpack_from("<II", blob, 60)
    (frac,) = struct.unpack_from("<d", blob, 68)
    body = blob[76:]
    n = len(body) // 8
    if n < 2:
        return Problem(member, None, None, "time-tag file has fewer than 2 tags")
    pairs = np.frombuffer(body[: n * 8], dtype="<u4").reshape(n, 2).astype(np.float64)
    return float(t_int) + float(frac), pairs


def parse_imu_csv(text: str, member: str) -> tuple[np.ndarray, list[Problem]]:
    """Raw IMU CSV rows (first and last line skipped: partial by construction)."""
    lines = text.splitlines()
    body = lines[1:-1]
    probs: list[Problem] = []
    try:
        a = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", ndmin=2)
    except ValueError:
        a = None
    if a is None or a.shape[1:] != (7,):
        for i, line in enumerate(body, start=2):
            parts = line.split(",")
            try:
                if len(parts) != 7:
                    raise ValueError(f"{len(parts)} fields, expected 7")
                [float(x) for x in parts]
            except ValueError as exc:
                probs.append(Problem(member, i, None, f"bad IMU line ({exc})"))
                if len(probs) >= 20:
                    break
        return np.zeros((0, 7)), probs or [Problem(member, None, None, "no IMU lines")]
    return a, probs


def read_rtklib(source: Path | bytes, limits: Limits) -> FlightLog:
    """Read an RTKLIB .pos + IMU CSV + time-tag ZIP (raises FlightLogError listing problems)."""
    content, name = load_bytes(source, limits)
    try:
        zf = open_zip(content, limits)
        roles = _classify(zf)
    except ZipLimitError as exc:
        raise fail([Problem(exc.member, None, None, exc.message)], name) from None
    except ZIP_ERRORS as exc:
        raise fail(
            [Problem(None, None, None, f"not a readable ZIP archive ({exc})")], name
        ) from None
    probs: list[Problem] = []
    for role, what in (
        ("pos", "an RTKLIB .pos solution"),
        ("tag", "a TIMETAG file"),
        ("imu", "the raw IMU CSV (7 columns)"),
    ):
        if role not in roles:
            probs.append(Problem(None, None, None, f"the archive lacks {what}"))
    if probs:
        raise fail(probs, name)
    try:
        blobs = read_members(zf, [zf.getinfo(n) for n in dict.fromkeys(roles.values())], limits)
    except ZipLimitError as exc:
        raise fail([Problem(exc.member, None, None, exc.message)], name) from None
    except ZIP_ERRORS as exc:
        raise fail([Problem(None, None, None, f"damaged ZIP member ({exc})")], name) from None
    opts: dict[str, Any] = {}
    if "options" in roles:
        try:
            opts = json.loads(blobs[roles["options"]].decode("utf-8"))
            if not isinstance(opts, dict):
                raise ValueError("not a JSON object")
        except (ValueError, UnicodeDecodeError) as exc:
            raise fail(
                [Problem(roles["options"], None, None, f"invalid options ({exc})")], name
            ) from None
    pos_text = blobs[roles["pos"]].decode("utf-8", errors="replace")
    imu_text = blobs[roles["imu"]].decode("utf-8", errors="replace")
    tag_blob = blobs[roles["tag"]]

    pos, pp = parse_pos(pos_text, roles["pos"])
    probs += pp
    imu, ip = parse_imu_csv(imu_text, roles["imu"])
    probs += ip
    tag = parse_tag(tag_blob, roles["tag"])
    if isinstance(tag, Problem):
        probs.append(tag)
    if probs:
        raise fail(probs, name)
    assert not isinstance(tag, Problem)
    start, pairs = tag
    extra: dict[str, Any] = {"imu_rows_raw": int(len(imu))}

    # de-duplicate exact repeats of the previous sample (values and counter)
    same = np.concatenate([[False], (imu[1:, :6] == imu[:-1, :6]).all(axis=1)])
    if same.any():
        extra["imu_repeated_rows_dropped"] = int(same.sum())
        imu = imu[~same]
    counter = imu[:, 6]
    c0, c1 = counter[0], counter[-1]
    if not c1 > c0:
        raise fail([Problem(roles["imu"], None, "counter", "IMU counter does not increase")], name)
    tick_last = pairs[-1, 0] / 1000.0
    t_imu = start + (counter - c0) / 1000.0 * tick_last / ((c1 - c0) / 1000.0)
    t_imu = t_imu + float(opts.get("imu_time_offset_s", 0.0))
    extra["imu_time_stretch"] = round(float(tick_last / ((c1 - c0) / 1000.0)), 9)

    acc = imu[:, 0:3] * G0
    gyr = np.radians(imu[:, 3:6])
    if "imu_rotation_deg" in opts:
        r = [float(x) for x in opts["imu_rotation_deg"]]
        C = rotation_rpy_deg(*r)
        extra["imu_axes"] = f"rotated to body FRD by options imu_rotation_deg {r}"
    elif float(np.median(acc[: min(len(acc), 200), 2])) > 0:
        C = rotation_rpy_deg(180.0, 0.0, 0.0)
        extra["imu_axes"] = (
            "sensor z reads +g at rest: axes taken as FLU and rolled 180 deg to FRD (forward "
            "axis = sensor x unless options.json gives imu_rotation_deg)"
        )
    else:
        C = np.eye(3)
        extra["imu_axes"] = "sensor axes taken as FRD"
    acc, gyr = acc @ C.T, gyr @ C.T

    q = pos["q"]
    ok = np.isin(q, _USABLE_Q)
    extra["gnss_q_counts"] = {str(int(k)): int((q == k).sum()) for k in np.unique(q)}
    v_n = np.column_stack([pos["v"][:, 0], pos["v"][:, 1], -pos["v"][:, 2]])
    sdp = pos["sd"]
    sdv = pos["sdv"]
    have_sig = np.isfinite(sdp[ok]).all() and (sdp[ok] > 0).all() and np.isfinite(sdv[ok]).all()
    have_sig = bool(have_sig and (sdv[ok] > 0).all())
    href = str(opts.get("height_reference", "msl+unknown-constant"))
    t_mid = float(pos["t"][0])
    utc_offset = -gps_minus_utc(t_mid)
    lever = opts.get("lever_arm_m", [0.0, 0.0, 0.0])
    parts = Parts(
        fmt=FORMAT,
        source=name,
        content=content,
        imu_member=roles["imu"],
        t_imu=t_imu,
        imu_kind="rates",
        a=acc,
        w=gyr,
        gnss_member=roles["pos"],
        t_gnss=pos["t"],
        lat_deg=pos["lat"],
        lon_deg=pos["lon"],
        alt_m=pos["h"],
        v_n=v_n,
        gnss_ok=ok,
        sigma_pos=sdp if have_sig else None,
        sigma_vel=sdv if have_sig else None,
        utc_offset=utc_offset,
        time_base="GPST (RTKLIB .pos times; IMU counter mapped through the time tags), UTC = "
        f"GPST - {gps_minus_utc(t_mid):g} s",
        height_reference=href,
        lever_arm_m=(float(lever[0]), float(lever[1]), float(lever[2])),
        heading_from_course=True,
        tail=opts.get("tail"),
        flight_id=opts.get("flight_id"),
        extra=extra,
    )
    return build_log(parts, limits)
