"""PX4 ULog (``.ulg``) reader, via pyulog (docs/formats.md).

IMU from ``sensor_combined`` (instance 0): ``gyro_rad`` [rad/s] and ``accelerometer_m_s2``
[m/s^2], body FRD, each the average over its integration interval; with
``gyro_integral_dt`` / ``accelerometer_integral_dt`` [us] present they are turned into
increments ``value * integral_dt`` (exact for PX4's averaged outputs), else into increments
by the trapezoid rule. Fallback: ``sensor_accel`` + ``sensor_gyro`` (instance 0, rates).
GNSS from ``vehicle_gps_position`` (else ``sensor_gps``), older (``lat``/``lon`` 1e-7 deg,
``alt_ellipsoid`` mm) and newer (``latitude_deg``, ``altitude_ellipsoid_m``) field names;
fixes with ``fix_type`` >= 3 are used; ``eph``/``epv``/``s_variance_m_s`` become the 1-sigma
columns. Barometric altitude from ``vehicle_air_data.baro_alt_meter`` when present.
Clock: ``timestamp`` (us since boot) mapped to UTC by ``time_utc_usec`` of the GNSS fixes.
Initial attitude: ``vehicle_attitude.q`` (the EKF2 estimate) at the first IMU sample,
as an initial value only. GNSS lever arm and latency from the initial parameters
``EKF2_GPS_POS_X/Y/Z`` and ``EKF2_GPS_DELAY`` (:mod:`._gnss_params`).
"""

from __future__ import annotations

import io
import logging
import math
from pathlib import Path

import numpy as np

from ..errors import Problem
from ..limits import Limits
from ..log import FlightLog
from ._common import AttitudeHint, Parts, build_log, fail, load_bytes
from ._gnss_params import px4_gnss
from ._quiet import output_to_debug_log

log = logging.getLogger(__name__)
FORMAT = "px4.ulog"
MAGIC = b"ULog\x01\x12\x35"

_TOPICS = [
    "sensor_combined",
    "sensor_accel",
    "sensor_gyro",
    "vehicle_gps_position",
    "sensor_gps",
    "vehicle_air_data",
    "vehicle_attitude",
]


def sniff(head: bytes, path: Path | None) -> bool:
    """A ULog file starts with its magic bytes."""
    return head.startswith(MAGIC)


def _topic(ulog: object, name: str) -> dict[str, np.ndarray] | None:
    best = None
    for d in getattr(ulog, "data_list", []):
        if d.name == name and (best is None or d.multi_id < best.multi_id):
            best = d
    if best is None or len(best.data.get("timestamp", ())) == 0:
        return None
    return best.data


def read_ulog(source: Path | bytes, limits: Limits) -> FlightLog:
    """Read a PX4 ULog into a :class:`FlightLog` (raises FlightLogError listing problems)."""
    content, name = load_bytes(source, limits)
    member = Path(name).name if name else "upload.ulg"
    try:
        from pyulog import ULog
    except ImportError:  # pragma: no cover - dependency declared in pyproject
        raise fail(
            [Problem(member, None, None, "reading ULog needs the pyulog package")], name
        ) from None
    if not content.startswith(MAGIC):
        raise fail([Problem(member, None, None, "not a ULog file (bad magic bytes)")], name)
    try:
        with output_to_debug_log(log, "pyulog"):
            ulog = ULog(io.BytesIO(content), _TOPICS, parse_header_only=False)
    except Exception as exc:  # pyulog raises assorted errors on damaged files
        raise fail(
            [Problem(member, None, None, f"damaged ULog file, cannot parse: {exc!s:.200}")], name
        ) from None
    probs: list[Problem] = []
    extra: dict[str, object] = {}
    if getattr(ulog, "file_corruption", False):
        extra["file_corruption"] = "pyulog found corrupt data and skipped it"
    info = getattr(ulog, "msg_info_dict", {})
    for key in ("sys_name", "ver_hw", "ver_sw_release", "sys_uuid"):
        if key in info:
            extra[f"ulog_{key}"] = str(info[key])

    # ---- IMU
    sc = _topic(ulog, "sensor_combined")
    imu_member = f"{member}:sensor_combined"
    t_imu = np.zeros(0)
    a = w = np.zeros((0, 3))
    kind = "rates"
    if sc is not None and all(f"gyro_rad[{i}]" in sc for i in range(3)):
        t_imu = sc["timestamp"].astype(np.float64) * 1e-6
        gyr = np.column_stack([sc[f"gyro_rad[{i}]"] for i in range(3)]).astype(np.float64)
        acc = np.column_stack([sc[f"accelerometer_m_s2[{i}]"] for i in range(3)]).astype(np.float64)
        gdt = sc.get("gyro_integral_dt")
        adt = sc.get("accelerometer_integral_dt")
        if gdt is not None and adt is not None and len(t_imu) > 2:
            gdt_s = gdt.astype(np.float64) * 1e-6
            adt_s = adt.astype(np.float64) * 1e-6
            dts = np.diff(t_imu)
            med = float(np.median(dts)) if len(dts) else 0.0
            # increments only when the integrals cover the sample spacing (not a sparse log)
            if med > 0 and abs(float(np.median(gdt_s)) - med) <= 0.2 * med:
                kind = "increments"
                a, w = acc * adt_s[:, None], gyr * gdt_s[:, None]
                extra["imu_source"] = "sensor_combined averages x integral_dt -> increments"
        if kind == "rates":
            a, w = acc, gyr
            extra["imu_source"] = "sensor_combined (rates, trapezoid increments)"
    else:
        sa, sg = _topic(ulog, "sensor_accel"), _topic(ulog, "sensor_gyro")
        if sa is not None and sg is not None:
            imu_member = f"{member}:sensor_accel+sensor_gyro"
            t_imu = sg["timestamp"].astype(np.float64) * 1e-6
            w = np.column_stack([sg[k] for k in ("x", "y", "z")]).astype(np.float64)
            ta = sa["timestamp"].astype(np.float64) * 1e-6
            acc = np.column_stack([sa[k] for k in ("x", "y", "z")]).astype(np.float64)
            a = np.column_stack([np.interp(t_imu, ta, acc[:, i]) for i in range(3)])
            extra["imu_source"] = "sensor_gyro + sensor_accel (interpolated to gyro times)"
        else:
            probs.append(
                Problem(
                    member,
                    None,
                    None,
                    "the log lacks IMU data (no sensor_combined, nor sensor_accel + sensor_gyro)",
                )
            )

    # ---- GNSS
    gnss_member = f"{member}:vehicle_gps_position"
    gp = _topic(ulog, "vehicle_gps_position")
    if gp is None:
        gp = _topic(ulog, "sensor_gps")
        gnss_member = f"{member}:sensor_gps"
    tg = np.zeros(0)
    lat = lon = alt = np.zeros(0)
    vn = np.zeros((0, 3))
    ok = sigp = sigv = None
    utc_offset = None
    height_ref = "ellipsoid"
    if gp is None:
        probs.append(Problem(member, None, None, "the log lacks GNSS (no vehicle_gps_position)"))
    else:
        tg = gp["timestamp"].astype(np.float64) * 1e-6
        if "latitude_deg" in gp:
            lat = gp["latitude_deg"].astype(np.float64)
            lon = gp["longitude_deg"].astype(np.float64)
            if "altitude_ellipsoid_m" in gp:
                alt = gp["altitude_ellipsoid_m"].astype(np.float64)
            else:
                alt, height_ref = gp["altitude_msl_m"].astype(np.float64), "msl+unknown-constant"
        else:
            lat = gp["lat"].astype(np.float64) * 1e-7
            lon = gp["lon"].astype(np.float64) * 1e-7
            if "alt_ellipsoid" in gp:
                alt = gp["alt_ellipsoid"].astype(np.float64) * 1e-3
            else:
                alt, height_ref = gp["alt"].astype(np.float64) * 1e-3, "msl+unknown-constant"
        vn = np.column_stack([gp[f"vel_{c}_m_s"] for c in "ned"]).astype(np.float64)
        ok = gp["fix_type"].astype(np.int64) >= 3
        if "vel_ned_valid" in gp:
            ok &= gp["vel_ned_valid"].astype(bool)
        if "eph" in gp and "epv" in gp and "s_variance_m_s" in gp:
            eph = gp["eph"].astype(np.float64)
            epv = gp["epv"].astype(np.float64)
            s = gp["s_variance_m_s"].astype(np.float64)
            # eph is the horizontal 1-sigma radius; split over north and east
            sigp = np.column_stack([eph / math.sqrt(2), eph / math.sqrt(2), epv])
            sigv = np.column_stack([s, s, s])
            fine = np.isfinite(sigp).all(axis=1) & (sigp > 0).all(axis=1) & (s > 0)
            if ok.any() and not fine[ok].all():
                sigp = sigv = None  # one source of sigma for the whole flight
        if "time_utc_usec" in gp:
            tu = gp["time_utc_usec"].astype(np.float64)
            good = ok & (tu > 0)
            if good.any():
                utc_offset = float(np.median(tu[good] * 1e-6 - tg[good]))
        extra["gnss_fix_types"] = sorted({int(x) for x in gp["fix_type"]})

    # ---- air data
    t_air = baro = None
    ad = _topic(ulog, "vehicle_air_data")
    if ad is not None and "baro_alt_meter" in ad:
        t_air = ad["timestamp"].astype(np.float64) * 1e-6
        baro = ad["baro_alt_meter"].astype(np.float64)

    # ---- attitude hint (EKF2's own estimate)
    hint = None
    va = _topic(ulog, "vehicle_attitude")
    if va is not None and all(f"q[{i}]" in va for i in range(4)):
        q = np.column_stack([va[f"q[{i}]"] for i in range(4)]).astype(np.float64)
        from ...kinematics.rotations import quat_normalize, quat_to_euler

        good = np.isfinite(q).all(axis=1) & (np.linalg.norm(q, axis=1) > 0.5)
        if good.any():
            eul = np.degrees(quat_to_euler(quat_normalize(q[good])))
            hint = AttitudeHint(
                va["timestamp"].astype(np.float64)[good] * 1e-6,
                eul,
                "vehicle_attitude (PX4 EKF2's own estimate)",
            )

    geo = px4_gnss(dict(getattr(ulog, "initial_parameters", {}) or {}))
    parts = Parts(
        fmt=FORMAT,
        source=name,
        content=content,
        imu_member=imu_member,
        t_imu=t_imu,
        imu_kind=kind,
        a=a,
        w=w,
        gnss_member=gnss_member,
        t_gnss=tg,
        lat_deg=lat,
        lon_deg=lon,
        alt_m=alt,
        v_n=vn,
        gnss_ok=ok,
        sigma_pos=sigp,
        sigma_vel=sigv,
        t_air=t_air,
        baro_alt_m=baro,
        utc_offset=utc_offset,
        time_base="ULog timestamp (us since boot) + GNSS time_utc_usec offset",
        height_reference=height_ref,
        lever_arm_m=geo.lever_arm_m,
        gnss_latency_s=geo.latency_s,
        source_notes=geo.notes,
        attitude_hint=hint,
        imu_serial=str(info["sys_uuid"]) if "sys_uuid" in info else None,
        extra=extra,
        problems=probs,
    )
    if probs:
        raise fail(probs, name)
    return build_log(parts, limits)
