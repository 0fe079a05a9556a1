"""Value checks on parsed CSV tables: time order, gaps, plausibility, stationarity (private)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..kinematics.earth import normal_gravity
from ._collect import Collector
from ._csv import Table
from .limits import Limits

FloatArray = NDArray[np.float64]


def valid_rows(table: Table, names: tuple[str, ...]) -> NDArray[np.bool_]:
    """Rows whose cells in ``names`` exist and were not already reported."""
    ok = np.ones(table.nrows, dtype=bool)
    for n in names:
        if n not in table.columns:
            return np.zeros(table.nrows, dtype=bool)
        ok &= ~table.reported[n]
    return ok


def check_time(member: str, table: Table, out: Collector) -> bool:
    """``t`` strictly increasing (over the rows whose t parsed); True when it is."""
    if "t" not in table.columns:
        return False
    ok = valid_rows(table, ("t",))
    rows = np.flatnonzero(ok)
    t = table.columns["t"][rows]
    lines = table.lines[rows]
    d = np.diff(t)
    clean = bool(ok.all())
    dup = np.flatnonzero(d == 0) + 1
    if dup.size:
        out.add_rows(
            member,
            "t",
            dup,
            lines,
            lambda i: f"duplicated time {float(t[i])!r} (same as line {lines[i - 1]})",
            "duplicated times",
        )
    back = np.flatnonzero(d < 0) + 1
    if back.size:
        out.add_rows(
            member,
            "t",
            back,
            lines,
            lambda i: (
                f"time {float(t[i])!r} is not after {float(t[i - 1])!r} on line {lines[i - 1]} "
                "(time must strictly increase)"
            ),
            "decreasing times",
        )
    return clean and not dup.size and not back.size


def check_gaps(table: Table, rate_hz: float, limits: Limits, out: Collector) -> None:
    """IMU steps longer than ``max_gap_periods`` nominal periods."""
    t = table.columns["t"]
    d = np.diff(t)
    period = 1.0 / rate_hz
    gap = np.flatnonzero(d > limits.max_gap_periods * period) + 1
    if gap.size:
        lines = table.lines
        out.add_rows(
            "imu.csv",
            "t",
            gap,
            lines,
            lambda i: (
                f"gap of {t[i] - t[i - 1]:.6g} s ({(t[i] - t[i - 1]) / period:.1f} "
                f"nominal periods) since line {lines[i - 1]}; at most {limits.max_gap_periods:g} "
                "allowed"
            ),
            "IMU gaps",
        )


def check_range(
    member: str, table: Table, name: str, lo: float, hi: float, unit: str, out: Collector
) -> None:
    """Every usable cell of ``name`` within ``[lo, hi]``."""
    if name not in table.columns:
        return
    x = table.columns[name]
    bad = np.flatnonzero(valid_rows(table, (name,)) & ~((x >= lo) & (x <= hi)))
    if bad.size:
        out.add_rows(
            member,
            name,
            bad,
            table.lines,
            lambda i: f"implausible value {float(x[i])!r} {unit}; expected {lo:g} … {hi:g} {unit}",
            "implausible values",
        )


def check_positive(member: str, table: Table, name: str, out: Collector) -> None:
    if name not in table.columns:
        return
    x = table.columns[name]
    bad = np.flatnonzero(valid_rows(table, (name,)) & ~(x > 0))
    if bad.size:
        out.add_rows(
            member,
            name,
            bad,
            table.lines,
            lambda i: f"a standard deviation must be positive, got {float(x[i])!r}",
            "non-positive standard deviations",
        )


def check_norm(
    member: str,
    table: Table,
    names: tuple[str, str, str],
    scale: FloatArray | None,
    limit: float,
    what: str,
    unit: str,
    out: Collector,
) -> None:
    """Vector magnitude ``|(x, y, z)| * scale`` at most ``limit`` (scale e.g. 1/dt)."""
    ok = valid_rows(table, names)
    if not ok.any():
        return
    v = np.column_stack([table.columns[n] for n in names])
    mag = np.sqrt(np.einsum("ij,ij->i", v, v))
    if scale is not None:
        ok &= np.isfinite(scale)
        mag = mag * np.where(np.isfinite(scale), scale, 0.0)
    bad = np.flatnonzero(ok & (mag > limit))
    if bad.size:
        out.add_rows(
            member,
            ",".join(names),
            bad,
            table.lines,
            lambda i: f"implausible {what} |{what[0]}| = {mag[i]:.6g} {unit}; at most {limit:g}",
            f"implausible {what}",
        )


def check_span(member: str, table: Table, lo: float, hi: float, out: Collector) -> None:
    """Rows of a GNSS/air member must lie within the IMU span ``[lo, hi]``."""
    ok = valid_rows(table, ("t",))
    t = table.columns["t"]
    bad = np.flatnonzero(ok & ((t < lo) | (t > hi)))
    if bad.size:
        out.add_rows(
            member,
            "t",
            bad,
            table.lines,
            lambda i: f"time {float(t[i])!r} lies outside the IMU span [{lo!r}, {hi!r}] s",
            "times outside the IMU span",
        )


def check_stationary(
    f: FloatArray,
    w: FloatArray,
    t: FloatArray,
    lat_deg: float,
    alt_m: float,
    limits: Limits,
    out: Collector,
) -> None:
    """Without an initial attitude the first ``stationary_window_s`` must be at rest."""
    head = "initial attitude missing and the log does not begin stationary"
    win = limits.stationary_window_s
    if t[-1] - t[0] < win:
        out.add("imu.csv", f"{head}: the log is shorter than the {win:g} s window", line=2)
        return
    n = int(np.searchsorted(t, t[0] + win, side="right"))
    g = float(normal_gravity(np.radians(lat_deg), alt_m))
    fw, ww = f[:n], w[:n]
    mean_w = float(np.linalg.norm(ww.mean(axis=0)))
    max_w = float(np.linalg.norm(ww, axis=1).max())
    mean_f = abs(float(np.linalg.norm(fw.mean(axis=0))) - g)
    max_f = float(np.abs(np.linalg.norm(fw, axis=1) - g).max())
    why = []
    if mean_w > limits.stationary_mean_rate:
        why.append(f"|mean omega| = {mean_w:.3g} rad/s > {limits.stationary_mean_rate:g}")
    if max_w > limits.stationary_max_rate:
        why.append(f"max |omega| = {max_w:.3g} rad/s > {limits.stationary_max_rate:g}")
    if mean_f > limits.stationary_mean_force:
        why.append(f"||mean f| - g| = {mean_f:.3g} m/s^2 > {limits.stationary_mean_force:g}")
    if max_f > limits.stationary_max_force:
        why.append(f"max ||f| - g| = {max_f:.3g} m/s^2 > {limits.stationary_max_force:g}")
    if why:
        out.add(
            "imu.csv",
            f"{head} (first {win:g} s, lines 2-{n + 1}: {'; '.join(why)})",
            line=2,
        )
