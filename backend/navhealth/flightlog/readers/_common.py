"""What every foreign-format reader shares: time scales, validation and assembly (private).

A reader parses its file into :class:`Parts` (arrays on the file's own clock, already in SI
units and body FRD / NED) and calls :func:`build_log`, which checks everything, lists every
problem in one :class:`FlightLogError`, defines the one clock (seconds since the first IMU
sample), picks the initial state and returns a complete :class:`FlightLog`.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...kinematics.earth import normal_gravity
from ...kinematics.increments import rates_to_increments
from ..errors import FlightLogError, Problem
from ..limits import Limits
from ..log import AirData, FlightLog, GnssData, ImuData, Initial, Manifest

FloatArray = NDArray[np.float64]

#: GPS time epoch as POSIX seconds (1980-01-06T00:00:00Z)
GPS_EPOCH_POSIX = 315964800.0

#: (first UTC instant as POSIX seconds, GPS - UTC [s]) for the leap seconds since 1999
_LEAPS = (
    (915148800.0, 13.0),  # 1999-01-01
    (1136073600.0, 14.0),  # 2006-01-01
    (1230768000.0, 15.0),  # 2009-01-01
    (1341100800.0, 16.0),  # 2012-07-01
    (1435708800.0, 17.0),  # 2015-07-01
    (1483228800.0, 18.0),  # 2017-01-01
)

#: placeholder start time when a log has no absolute time at all (flagged in Manifest.extra)
NO_UTC = "1970-01-01T00:00:00Z"

#: horizontal GNSS speed above which the course is taken as the heading [m/s]
COURSE_MIN_SPEED = 3.0


def gps_minus_utc(gpst_posix: float) -> float:
    """GPS - UTC [s] at a GPS-time instant written as POSIX-style seconds of the GPST calendar."""
    off = 13.0
    for start, leap in _LEAPS:
        if gpst_posix - leap >= start:
            off = leap
    return off


def gps_week_to_posix(week: FloatArray | float, seconds_of_week: FloatArray | float) -> FloatArray:
    """GPS week + seconds of week -> GPST calendar seconds (POSIX-style, no leap seconds)."""
    return GPS_EPOCH_POSIX + np.asarray(week, float) * 604800.0 + np.asarray(seconds_of_week, float)


def iso_utc(posix: float) -> str:
    """ISO-8601 UTC with millisecond resolution and a ``Z``."""
    t = _dt.datetime.fromtimestamp(posix, tz=_dt.UTC)
    return t.strftime("%Y-%m-%dT%H:%M:%S.") + f"{t.microsecond // 1000:03d}Z"


def content_id(data: bytes) -> str:
    """Short stable content hash, used for default flight ids."""
    return hashlib.sha256(data).hexdigest()[:12]


def load_bytes(source: Path | bytes, limits: Limits | None = None) -> tuple[bytes, str | None]:
    """The source's bytes and its name (None for in-memory uploads).

    Raises
    ------
    FlightLogError
        When the file is larger than ``limits.max_total_bytes`` (it is not read).
    """
    if isinstance(source, bytes):
        data, name = source, None
        size = len(data)
    else:
        name = str(source)
        size = Path(source).stat().st_size
    if limits is not None and size > limits.max_total_bytes:
        raise fail(
            [
                Problem(
                    Path(name).name if name else None,
                    None,
                    None,
                    f"file is {size} bytes; the limit is {limits.max_total_bytes} bytes",
                )
            ],
            name,
        )
    if isinstance(source, bytes):
        return source, None
    return Path(source).read_bytes(), name


def rotation_rpy_deg(roll: float, pitch: float, yaw: float) -> FloatArray:
    """C_bs for a sensor mounted at ZYX Euler angles (deg): ``v_body = C_bs @ v_sensor``."""
    r, p, y = (math.radians(a) for a in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


@dataclass
class AttitudeHint:
    """An attitude the log itself records (autopilot estimate), used as an initial value only."""

    t: FloatArray  # file clock [s]
    euler_deg: FloatArray  # (K, 3) roll, pitch, heading
    source: str  # e.g. "ATT message (ArduPilot's own estimate)"


@dataclass
class Parts:
    """A parsed foreign log on its own clock, SI units, body FRD, NED (input to build_log)."""

    fmt: str
    source: str | None
    content: bytes
    imu_member: str
    t_imu: FloatArray
    imu_kind: str  # "rates" (acc m/s^2, gyr rad/s samples) | "increments" (dv m/s, dtheta rad)
    a: FloatArray  # (N, 3) acc or dv
    w: FloatArray  # (N, 3) gyr or dtheta
    gnss_member: str
    t_gnss: FloatArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    alt_m: FloatArray
    v_n: FloatArray
    gnss_ok: NDArray[np.bool_] | None = None  # usable fixes (fix type etc.)
    sigma_pos: FloatArray | None = None
    sigma_vel: FloatArray | None = None
    t_air: FloatArray | None = None
    baro_alt_m: FloatArray | None = None
    #: UTC POSIX seconds = file clock + utc_offset (None: the file has no absolute time)
    utc_offset: float | None = None
    time_base: str = ""
    height_reference: str = "ellipsoid"
    lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gnss_latency_s: float = 0.0
    #: what was taken from where (the report's ``source_notes``)
    source_notes: list[str] = field(default_factory=list)
    attitude_hint: AttitudeHint | None = None
    heading_from_course: bool = False
    imu_serial: str | None = None
    aircraft_type: str | None = None
    tail: str | None = None
    flight_id: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)


def fail(problems: list[Problem], source: str | None) -> FlightLogError:
    """The reader's one error (at least one problem)."""
    return FlightLogError(
        problems or [Problem(None, None, None, "flight log could not be read")], source
    )


def _finite_rows(x: FloatArray) -> NDArray[np.bool_]:
    fin = np.isfinite(np.asarray(x, dtype=float))
    return np.asarray(fin.all(axis=1) if fin.ndim == 2 else fin, dtype=bool)


def build_log(p: Parts, limits: Limits) -> FlightLog:
    """Check a parsed foreign log and assemble the :class:`FlightLog` (see module docstring).

    Raises
    ------
    FlightLogError
        Listing every problem found (nothing half-built is returned).
    """
    probs = list(p.problems)
    extra: dict[str, Any] = {"source_format": p.fmt, **p.extra}
    if p.source_notes:
        extra["source_notes"] = list(p.source_notes)
    im, gm = p.imu_member, p.gnss_member

    # ---- IMU -----------------------------------------------------------------------------
    t = np.asarray(p.t_imu, float)
    a = np.asarray(p.a, float).reshape(-1, 3) if len(t) else np.zeros((0, 3))
    w = np.asarray(p.w, float).reshape(-1, 3) if len(t) else np.zeros((0, 3))
    if len(t) < 3:
        probs.append(Problem(im, None, None, f"only {len(t)} IMU samples; at least 3 are needed"))
    else:
        bad = np.flatnonzero(~(np.isfinite(t) & _finite_rows(a) & _finite_rows(w)))
        for i in bad[:10].tolist():
            probs.append(Problem(im, None, None, f"sample {i}: non-finite time or value"))
        if bad.size > 10:
            probs.append(Problem(im, None, None, f"… and {bad.size - 10} more non-finite samples"))
        if not bad.size:
            d = np.diff(t)
            back = np.flatnonzero(d < 0)
            for i in back[:10].tolist():
                probs.append(
                    Problem(
                        im,
                        None,
                        None,
                        f"sample {i + 1}: time {t[i + 1]!r} s is before the previous {t[i]!r} s",
                    )
                )
            if back.size > 10:
                probs.append(Problem(im, None, None, f"… and {back.size - 10} more time reversals"))
            if not back.size:
                keep = np.concatenate([[True], d > 0])
                if not keep.all():
                    extra["imu_duplicate_times_dropped"] = int((~keep).sum())
                    t, a, w = t[keep], a[keep], w[keep]
    rate = None
    if not probs and len(t) >= 3:
        dt = np.diff(t)
        rate = 1.0 / float(np.median(dt))
        big = dt > limits.max_gap_periods / rate
        if big.any():
            extra["imu_gaps"] = int(big.sum())
            extra["imu_max_gap_s"] = round(float(dt.max()), 6)
        # units sanity (catches g vs m/s^2, deg/s vs rad/s)
        if p.imu_kind == "increments":
            f_mag = np.linalg.norm(a[1:], axis=1) / dt
            w_mag = np.linalg.norm(w[1:], axis=1) / dt
        else:
            f_mag = np.linalg.norm(a, axis=1)
            w_mag = np.linalg.norm(w, axis=1)
        med_f = float(np.median(f_mag))
        if not 4.0 <= med_f <= 20.0:
            probs.append(
                Problem(
                    im,
                    None,
                    None,
                    f"median specific force {med_f:.4g} m/s^2 is not near g (units wrong?)",
                )
            )
        med_w = float(np.median(w_mag))
        if med_w > limits.max_angular_rate:
            probs.append(
                Problem(im, None, None, f"median angular rate {med_w:.4g} rad/s (units wrong?)")
            )
        n_f = int((f_mag > limits.max_specific_force).sum())
        n_w = int((w_mag > limits.max_angular_rate).sum())
        if n_f or n_w:
            extra["imu_implausible_samples"] = {"specific_force": n_f, "angular_rate": n_w}

    # ---- GNSS ----------------------------------------------------------------------------
    tg = np.asarray(p.t_gnss, float)
    pos = np.column_stack([p.lat_deg, p.lon_deg, p.alt_m]) if len(tg) else np.zeros((0, 3))
    vn = np.asarray(p.v_n, float).reshape(-1, 3) if len(tg) else np.zeros((0, 3))
    ok = np.ones(len(tg), bool) if p.gnss_ok is None else np.asarray(p.gnss_ok, bool).copy()
    ok &= np.isfinite(tg) & _finite_rows(pos) & _finite_rows(vn)
    ok &= (np.abs(pos[:, 0]) <= 90.0) & (np.abs(pos[:, 1]) <= 180.0)
    ok &= ~((pos[:, 0] == 0.0) & (pos[:, 1] == 0.0))
    ok &= (pos[:, 2] >= limits.min_alt_m) & (pos[:, 2] <= limits.max_alt_m)
    ok &= np.linalg.norm(vn, axis=1) <= limits.max_speed_mps
    sp = p.sigma_pos
    sv = p.sigma_vel
    if sp is not None and sv is not None:
        sp = np.asarray(sp, float).reshape(-1, 3)
        sv = np.asarray(sv, float).reshape(-1, 3)
        ok &= (sp > 0).all(axis=1) & (sv > 0).all(axis=1) & _finite_rows(sp) & _finite_rows(sv)
    else:
        sp = sv = None
    n_unusable = int((~ok).sum())
    if len(t) >= 1 and np.isfinite(t[[0, -1]]).all() and len(tg):
        inside = (tg >= t[0]) & (tg <= t[-1])
        extra_out = int((ok & ~inside).sum())
        if extra_out:
            extra["gnss_outside_imu_span_dropped"] = extra_out
        ok &= inside
    if len(tg) and ok.any():
        # strictly increasing GNSS times among the kept fixes
        idx = np.flatnonzero(ok)
        dup = np.flatnonzero(np.diff(tg[idx]) <= 0) + 1
        if dup.size:
            ok[idx[dup]] = False
            extra["gnss_duplicate_times_dropped"] = int(dup.size)
    if n_unusable:
        extra["gnss_unusable_fixes_dropped"] = n_unusable
    if int(ok.sum()) < 2:
        why = (
            f"{len(tg)} GNSS records, {n_unusable} without a usable fix"
            if len(tg)
            else "no GNSS records"
        )
        probs.append(
            Problem(
                gm,
                None,
                None,
                f"the log lacks usable GNSS fixes within the IMU span ({why}); the analysis "
                "needs position and velocity fixes",
            )
        )

    if probs:
        raise fail(probs, p.source)
    assert rate is not None

    t0 = float(t[0])
    tg, pos, vn = tg[ok] - t0, pos[ok], vn[ok]
    if sp is not None and sv is not None:
        sp, sv = sp[ok], sv[ok]
    gnss = GnssData(
        t=tg,
        lat_deg=pos[:, 0].copy(),
        lon_deg=pos[:, 1].copy(),
        alt_m=pos[:, 2].copy(),
        v_n=vn.copy(),
        sigma_pos=sp,
        sigma_vel=sv,
    )
    ti = t - t0
    if p.imu_kind == "increments":
        imu = ImuData(t=ti, dv=a, dtheta=w)
    else:
        inc = rates_to_increments(ti, a, w, rate)
        imu = ImuData(t=ti, dv=inc.dv, dtheta=inc.dtheta)

    air = None
    if p.t_air is not None and p.baro_alt_m is not None and len(p.t_air):
        ta = np.asarray(p.t_air, float)
        ba = np.asarray(p.baro_alt_m, float)
        keep = np.isfinite(ta) & np.isfinite(ba) & (ta >= t[0]) & (ta <= t[-1])
        keep &= (ba >= limits.min_alt_m) & (ba <= limits.max_alt_m)
        if keep.any():
            idx = np.flatnonzero(keep)
            idx = idx[np.concatenate([[True], np.diff(ta[idx]) > 0])]
            air = AirData(t=ta[idx] - t0, baro_alt_m=ba[idx])

    # ---- one clock ---------------------------------------------------------------------
    defaulted = {}
    if p.utc_offset is not None:
        start_utc = iso_utc(t0 + p.utc_offset)
        extra["time_base"] = p.time_base or "file clock mapped to UTC"
    else:
        start_utc = NO_UTC
        defaulted["start_utc_defaulted"] = True
        extra["time_base"] = (
            (p.time_base or "file's own clock")
            + "; the log has no absolute time: start_utc is a placeholder (give start_utc "
            "with the upload)"
        )
    extra["file_clock_start_s"] = t0
    tail = p.tail or "UNKNOWN"
    if not p.tail:
        defaulted["tail_defaulted"] = True
    flight_id = p.flight_id or f"{p.fmt.split('.')[0].split('/')[0]}-{content_id(p.content)}"
    if not p.flight_id:
        defaulted["flight_id_defaulted"] = True
    extra.update(defaulted)

    # ---- initial state -----------------------------------------------------------------
    lat0, lon0, h0 = (float(x) for x in pos[0])
    v0 = vn[0]
    roll = pitch = heading = None
    f_b, w_b, stationary = _start_stats(imu, lat0, h0, limits)
    if p.attitude_hint is not None and len(p.attitude_hint.t):
        k = int(np.argmin(np.abs(np.asarray(p.attitude_hint.t) - t0)))
        if abs(float(p.attitude_hint.t[k]) - t0) <= 1.0:
            roll, pitch, heading = (float(x) for x in p.attitude_hint.euler_deg[k])
            heading %= 360.0
            extra["initial_attitude_source"] = (
                f"{p.attitude_hint.source} at t = {float(p.attitude_hint.t[k]) - t0:+.3f} s "
                "(initial value only; the analysis estimates attitude itself)"
            )
    if roll is None and p.heading_from_course and stationary:
        got = _course_heading(imu, gnss, f_b)
        if got is not None:
            roll, pitch, heading, how = got
            extra["initial_attitude_source"] = how
    if roll is None:
        if stationary:
            extra["initial_attitude_source"] = (
                "none in the log: coarse alignment on the stationary start (levelling + "
                "gyrocompassing; gyrocompassing needs gyros that resolve the earth rate, "
                "which MEMS gyros do not)"
            )
        else:
            raise fail(
                [
                    Problem(
                        im,
                        None,
                        None,
                        "the log lacks an initial attitude: it records no attitude of its own, "
                        "does not begin stationary (first "
                        f"{limits.stationary_window_s:g} s), and "
                        + (
                            "the GNSS course cannot be used"
                            if p.heading_from_course
                            else "its vehicle type does not allow heading from the GNSS course"
                        ),
                    )
                ],
                p.source,
            )
    initial = Initial(
        lat_deg=lat0,
        lon_deg=lon0,
        alt_m=h0,
        vn=float(v0[0]),
        ve=float(v0[1]),
        vd=float(v0[2]),
        roll_deg=roll,
        pitch_deg=pitch,
        heading_deg=heading,
    )
    extra["initial_from_gnss_fix_at_s"] = float(tg[0])
    if p.height_reference != "ellipsoid":
        extra["height_note"] = (
            "heights are mean-sea-level, taken as ellipsoidal plus an unknown constant (the "
            "geoid undulation, nearly constant over one flight); see docs/formats.md"
        )
    gnss_rate = 1.0 / float(np.median(np.diff(tg))) if len(tg) > 1 else None
    manifest = Manifest(
        tail=tail,
        flight_id=flight_id,
        start_utc=start_utc,
        imu_kind=p.imu_kind,
        imu_rate_hz=float(rate),
        initial=initial,
        imu_serial=p.imu_serial,
        imu_frame="FRD",
        gnss_serial=None,
        gnss_rate_hz=gnss_rate,
        lever_arm_m=tuple(float(x) for x in p.lever_arm_m),  # type: ignore[arg-type]
        gnss_latency_s=float(p.gnss_latency_s),
        aircraft_type=p.aircraft_type,
        sensor_model=None,
        height_reference=p.height_reference,
        extra=extra,
    )
    return FlightLog(manifest=manifest, imu=imu, gnss=gnss, air=air, truth=None)


def _start_stats(
    imu: ImuData, lat_deg: float, h: float, limits: Limits
) -> tuple[FloatArray, FloatArray, bool]:
    """Mean specific force and rate over the start window, and whether it looks stationary."""
    t = imu.t
    win = limits.stationary_window_s
    n = int(np.searchsorted(t, t[0] + win, side="right"))
    n = max(n, 2)
    dt = np.diff(t[:n])
    f = imu.dv[1:n] / dt[:, None]
    w = imu.dtheta[1:n] / dt[:, None]
    f_b = f.mean(axis=0)
    w_b = w.mean(axis=0)
    g = float(normal_gravity(math.radians(lat_deg), h))
    stationary = bool(
        t[-1] - t[0] >= win
        and np.linalg.norm(w_b) <= limits.stationary_mean_rate
        and np.linalg.norm(w, axis=1).max() <= limits.stationary_max_rate
        and abs(np.linalg.norm(f_b) - g) <= limits.stationary_mean_force
        and np.abs(np.linalg.norm(f, axis=1) - g).max() <= limits.stationary_max_force
    )
    return f_b, w_b, stationary


def levelling_deg(f_b: FloatArray) -> tuple[float, float]:
    """Roll and pitch [deg] from a mean specific force at rest (body FRD)."""
    roll = math.atan2(-f_b[1], -f_b[2])
    pitch = math.atan2(f_b[0], math.hypot(f_b[1], f_b[2]))
    return math.degrees(roll), math.degrees(pitch)


def _course_heading(
    imu: ImuData, gnss: GnssData, f_b: FloatArray
) -> tuple[float, float, float, str] | None:
    """Levelling + heading from the GNSS course at the first moving fix, carried back to t0.

    Heading at t0 = course at t_move minus the yaw turned between t0 and t_move (the body
    rates integrated with the levelled roll/pitch). Valid for vehicles whose x axis points
    along the velocity (cars, fixed-wing aircraft), not for multirotors.
    """
    roll, pitch = levelling_deg(f_b)
    speed = np.hypot(gnss.v_n[:, 0], gnss.v_n[:, 1])
    moving = np.flatnonzero(speed >= COURSE_MIN_SPEED)
    if not moving.size:
        return None
    j = int(moving[0])
    t_move = float(gnss.t[j])
    course = math.degrees(math.atan2(gnss.v_n[j, 1], gnss.v_n[j, 0]))
    k = int(np.searchsorted(imu.t, t_move, side="right"))
    r, p = math.radians(roll), math.radians(pitch)
    dth = imu.dtheta[1:k].sum(axis=0) if k > 1 else np.zeros(3)
    dpsi = (math.sin(r) * dth[1] + math.cos(r) * dth[2]) / math.cos(p)
    heading = (course - math.degrees(dpsi)) % 360.0
    how = (
        f"levelling on the stationary start + heading from the GNSS course at t = {t_move:.2f} s "
        f"(speed {speed[j]:.1f} m/s) carried back by the gyro yaw ({math.degrees(dpsi):+.1f} deg); "
        "assumes the body x axis points along the velocity"
    )
    return roll, pitch, heading, how
