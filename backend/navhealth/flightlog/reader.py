"""Read and validate a format-v1 flight log (docs/flightlog-v1.md).

:func:`read_flightlog` either returns a complete, validated :class:`FlightLog` or raises one
:class:`FlightLogError` listing every problem found, each with its member, line and column.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from ..kinematics.increments import rates_to_increments
from . import _checks as ck
from ._archive import MANIFEST, read_members
from ._collect import Collector
from ._csv import Table, parse_csv
from .errors import FlightLogError
from .limits import DEFAULT_LIMITS, Limits
from .log import AirData, FlightLog, GnssData, ImuData, Manifest, Truth
from .manifest import parse_manifest
from .units import check_units, with_unit_warnings

FloatArray = NDArray[np.float64]

IMU_COLUMNS = {
    "increments": ("t", "dvx", "dvy", "dvz", "dthx", "dthy", "dthz"),
    "rates": ("t", "ax", "ay", "az", "wx", "wy", "wz"),
}
GNSS_COLUMNS = ("t", "lat_deg", "lon_deg", "alt_m", "vn", "ve", "vd")
GNSS_SIGMA = ("sn", "se", "sd", "svn", "sve", "svd")
AIR_COLUMNS = ("t", "baro_alt_m")
AIR_OPTIONAL = ("tas_mps",)
TRUTH_COLUMNS = (
    "t",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "vn",
    "ve",
    "vd",
    "roll_deg",
    "pitch_deg",
    "heading_deg",
    "accel_x",
    "accel_y",
    "accel_z",
    "gyro_x",
    "gyro_y",
    "gyro_z",
)


def _source_name(source: object) -> str | None:
    if isinstance(source, str | Path):
        return str(source)
    name = getattr(source, "name", None)
    return name if isinstance(name, str) else None


def _guess_kind(blob: bytes) -> str | None:
    head = blob[:200].lstrip(b"\xef\xbb\xbf").split(b"\n", 1)[0].decode("ascii", "replace")
    names = {h.strip() for h in head.split(",")}
    for kind, cols in IMU_COLUMNS.items():
        if names & set(cols[1:]):
            return kind
    return None


def _stack(table: Table, names: tuple[str, ...]) -> FloatArray:
    return np.ascontiguousarray(np.column_stack([table.columns[n] for n in names]))


def _col(table: Table, name: str) -> FloatArray:
    return np.ascontiguousarray(table.columns[name])


def read_flightlog(
    source: str | Path | bytes | BinaryIO, *, limits: Limits = DEFAULT_LIMITS, truth: bool = True
) -> FlightLog:
    """Read a format-v1 flight log, validating everything.

    Parameters
    ----------
    source : str, Path, bytes or binary file
        The ZIP archive: a path, its bytes, or an open binary file (read whole if it cannot
        seek).
    limits : Limits
        Archive-size and plausibility limits (``DEFAULT_LIMITS`` documents the defaults).
    truth : bool
        Read and check ``truth.csv`` when present; ``False`` leaves it compressed and unread
        (``log.truth`` is then ``None``): analysis does not use it.

    Returns
    -------
    FlightLog
        Complete and validated; a rate-form IMU is converted to increments (trapezoid rule,
        :func:`navhealth.kinematics.increments.rates_to_increments`); ``manifest.imu_kind``
        keeps what the file held, ``manifest.imu_rate_hz`` is inferred from the median
        sample interval when the manifest omits it.

    Raises
    ------
    FlightLogError
        Listing every problem found in all members, each with member, line and column.
    """
    out = Collector(limits.max_rows_per_check)
    members = read_members(source, limits, out, skip=() if truth else ("truth.csv",))
    kwargs: dict[str, Any] | None = None
    kind: str | None = None
    if MANIFEST in members:
        kwargs, kind = parse_manifest(members[MANIFEST], limits, out)
    if kind is None and "imu.csv" in members:
        kind = _guess_kind(members["imu.csv"])  # keep checking imu.csv despite the manifest

    tables: dict[str, Table | None] = {}
    specs: dict[str, tuple[tuple[str, ...], tuple[tuple[str, ...], ...]]] = {
        "gnss.csv": (GNSS_COLUMNS, (GNSS_SIGMA,)),
        "air.csv": (AIR_COLUMNS, (AIR_OPTIONAL,)),
        "truth.csv": (TRUTH_COLUMNS, ()),
    }
    if kind is not None:
        specs["imu.csv"] = (IMU_COLUMNS[kind], ())
    for member in ("imu.csv", "gnss.csv", "air.csv", "truth.csv"):
        if member in members and member in specs:
            required, groups = specs[member]
            tables[member] = parse_csv(member, members.pop(member), required, groups, out)

    time_ok = {m: ck.check_time(m, tab, out) for m, tab in tables.items() if tab is not None}

    # IMU: rate, gaps, plausibility
    imu_tab = tables.get("imu.csv")
    rate = kwargs["imu_rate_hz"] if kwargs else None
    f = w = None
    if imu_tab is not None and kind is not None:
        if imu_tab.nrows < 2:
            out.add("imu.csv", "the IMU needs at least 2 rows", line=2)
        elif time_ok.get("imu.csv"):
            t = imu_tab.columns["t"]
            median = float(np.median(np.diff(t)))
            if rate is None:
                rate = 1.0 / median
            elif abs(rate * median - 1.0) > limits.rate_tolerance:
                out.add(
                    MANIFEST,
                    f"{rate:g} Hz disagrees with imu.csv's median sample interval "
                    f"{median:.6g} s ({1.0 / median:.6g} Hz)",
                    column="imu.rate_hz",
                )
            ck.check_gaps(imu_tab, rate, limits, out)
        cols = IMU_COLUMNS[kind]
        scale = None
        if kind == "increments":
            if time_ok.get("imu.csv") and rate is not None:
                dt = np.empty(imu_tab.nrows)
                dt[0] = 1.0 / rate
                dt[1:] = np.diff(imu_tab.columns["t"])
                scale = 1.0 / dt
            else:
                scale = np.full(imu_tab.nrows, np.nan)  # no trustworthy dt: skip the check
        ck.check_norm(
            "imu.csv",
            imu_tab,
            cols[1:4],
            scale,
            limits.max_specific_force,
            "specific force",
            "m/s^2",
            out,
        )
        ck.check_norm(
            "imu.csv",
            imu_tab,
            cols[4:7],
            scale,
            limits.max_angular_rate,
            "angular rate",
            "rad/s",
            out,
        )
        complete = all(c in imu_tab.columns for c in cols)
        if complete and scale is not None and np.isfinite(scale).all():
            f = _stack(imu_tab, cols[1:4]) * scale[:, None]
            w = _stack(imu_tab, cols[4:7]) * scale[:, None]
        elif complete and kind == "rates":
            f, w = _stack(imu_tab, cols[1:4]), _stack(imu_tab, cols[4:7])

    # value ranges
    alt = (limits.min_alt_m, limits.max_alt_m)
    vmax = limits.max_speed_mps
    for member in ("gnss.csv", "truth.csv"):
        tab = tables.get(member)
        if tab is None:
            continue
        ck.check_range(member, tab, "lat_deg", -90.0, 90.0, "deg", out)
        ck.check_range(member, tab, "lon_deg", -180.0, 180.0, "deg", out)
        ck.check_range(member, tab, "alt_m", *alt, "m", out)
        ck.check_norm(member, tab, ("vn", "ve", "vd"), None, vmax, "speed", "m/s", out)
    gnss_tab = tables.get("gnss.csv")
    if gnss_tab is not None:
        for name in GNSS_SIGMA:
            ck.check_positive("gnss.csv", gnss_tab, name, out)
    air_tab = tables.get("air.csv")
    if air_tab is not None:
        ck.check_range("air.csv", air_tab, "baro_alt_m", *alt, "m", out)
        ck.check_range("air.csv", air_tab, "tas_mps", 0.0, vmax, "m/s", out)
    truth_tab = tables.get("truth.csv")
    if truth_tab is not None:
        ck.check_range("truth.csv", truth_tab, "roll_deg", -180.0, 180.0, "deg", out)
        ck.check_range("truth.csv", truth_tab, "pitch_deg", -90.0, 90.0, "deg", out)
        ck.check_range("truth.csv", truth_tab, "heading_deg", -360.0, 360.0, "deg", out)

    # times of the other members against the IMU's
    if imu_tab is not None and time_ok.get("imu.csv") and rate is not None:
        t_imu = imu_tab.columns["t"]
        lo, hi = float(t_imu[0] - 1.0 / rate), float(t_imu[-1] + 1.0 / rate)
        for member in ("gnss.csv", "air.csv"):
            tab = tables.get(member)
            if tab is not None and "t" in tab.columns:
                ck.check_span(member, tab, lo, hi, out)
        if truth_tab is not None and "t" in truth_tab.columns:
            tt = truth_tab.columns["t"]
            off = np.flatnonzero(ck.valid_rows(truth_tab, ("t",)) & ~np.isin(tt, t_imu))
            if off.size:
                out.add_rows(
                    "truth.csv",
                    "t",
                    off,
                    truth_tab.lines,
                    lambda i: f"time {float(tt[i])!r} is not an IMU epoch (truth is at IMU epochs)",
                    "times that are not IMU epochs",
                )

    # units: g for m/s^2, deg/s for rad/s, when the log's own magnitudes prove it
    unit_warnings: list[str] = []
    if f is not None and w is not None and gnss_tab is not None and kwargs is not None and not out:
        assert imu_tab is not None and kind is not None and rate is not None
        unit_warnings = _check_units(imu_tab, kind, f, w, gnss_tab, kwargs, rate, out)

    # coarse alignment needs a stationary start
    if kwargs is not None and not kwargs["initial"].has_attitude and f is not None and not out:
        assert w is not None and imu_tab is not None
        ini = kwargs["initial"]
        ck.check_stationary(f, w, imu_tab.columns["t"], ini.lat_deg, ini.alt_m, limits, out)

    if out or kwargs is None or imu_tab is None or gnss_tab is None or kind is None:
        if not out:  # defensive: every path that drops a member reports why
            out.add(None, "flight log could not be read")
        raise FlightLogError(out.problems, source=_source_name(source))
    assert rate is not None
    log = _build(kwargs, kind, rate, imu_tab, gnss_tab, air_tab, truth_tab)
    return with_unit_warnings(log, unit_warnings)


def _check_units(
    imu_tab: Table,
    kind: str,
    f: FloatArray,
    w: FloatArray,
    gnss_tab: Table,
    kwargs: dict[str, Any],
    rate: float,
    out: Collector,
) -> list[str]:
    """Unit proofs become problems on the IMU columns; the suggestive evidence is returned."""
    if not all(c in gnss_tab.columns for c in ("t", "vn", "ve", "vd")):
        return []
    t = imu_tab.columns["t"]
    dt = np.empty(t.size)
    dt[0] = 1.0 / rate
    dt[1:] = np.diff(t)
    ini = kwargs["initial"]
    ev = check_units(
        t,
        f * dt[:, None],
        w * dt[:, None],
        gnss_tab.columns["t"],
        _stack(gnss_tab, ("vn", "ve", "vd")),
        rate_hz=rate,
        lat_deg=ini.lat_deg,
        alt_m=ini.alt_m,
    )
    cols = IMU_COLUMNS[kind]
    for msg in ev.errors:
        names = cols[1:4] if msg.startswith("accelerometer") else cols[4:7]
        out.add("imu.csv", msg, column=",".join(names))
    return ev.warnings


def _build(
    kwargs: dict[str, Any],
    kind: str,
    rate: float,
    imu_tab: Table,
    gnss_tab: Table,
    air_tab: Table | None,
    truth_tab: Table | None,
) -> FlightLog:
    kwargs = dict(kwargs, imu_rate_hz=float(rate))
    manifest = Manifest(**kwargs)
    cols = IMU_COLUMNS[kind]
    t = _col(imu_tab, "t")
    if kind == "increments":
        imu = ImuData(t=t, dv=_stack(imu_tab, cols[1:4]), dtheta=_stack(imu_tab, cols[4:7]))
    else:
        inc = rates_to_increments(t, _stack(imu_tab, cols[1:4]), _stack(imu_tab, cols[4:7]), rate)
        imu = ImuData(t=t, dv=inc.dv, dtheta=inc.dtheta)
    has_sigma = "sn" in gnss_tab.columns
    gnss = GnssData(
        t=_col(gnss_tab, "t"),
        lat_deg=_col(gnss_tab, "lat_deg"),
        lon_deg=_col(gnss_tab, "lon_deg"),
        alt_m=_col(gnss_tab, "alt_m"),
        v_n=_stack(gnss_tab, ("vn", "ve", "vd")),
        sigma_pos=_stack(gnss_tab, ("sn", "se", "sd")) if has_sigma else None,
        sigma_vel=_stack(gnss_tab, ("svn", "sve", "svd")) if has_sigma else None,
    )
    air = None
    if air_tab is not None:
        air = AirData(
            t=_col(air_tab, "t"),
            baro_alt_m=_col(air_tab, "baro_alt_m"),
            tas_mps=_col(air_tab, "tas_mps") if "tas_mps" in air_tab.columns else None,
        )
    truth = None
    if truth_tab is not None:
        truth = Truth(
            t=_col(truth_tab, "t"),
            lat_deg=_col(truth_tab, "lat_deg"),
            lon_deg=_col(truth_tab, "lon_deg"),
            alt_m=_col(truth_tab, "alt_m"),
            v_n=_stack(truth_tab, ("vn", "ve", "vd")),
            euler_deg=_stack(truth_tab, ("roll_deg", "pitch_deg", "heading_deg")),
            accel_err=_stack(truth_tab, ("accel_x", "accel_y", "accel_z")),
            gyro_err=_stack(truth_tab, ("gyro_x", "gyro_y", "gyro_z")),
        )
    return FlightLog(manifest=manifest, imu=imu, gnss=gnss, air=air, truth=truth)
