"""Whether a flight gave its statistics enough data to judge a unit (pure).

A state of ``serviceable`` means "no statistic crossed its tolerance"; on a log too short for
the statistics to exist it would mean nothing. The thresholds follow from what the
statistics need:

* a sensor axis is judged by F_S, the mean of beta_S over a trailing window of ``window_s``
  (120 s) that has at least ``MIN_TESTABLE`` of its epochs testable
  (:func:`navhealth.diagnostics.sensors.windowed_mean`); its tolerances were calibrated for
  that window. A record shorter than the window, or one with no window testable enough,
  has no F_S at all (``F_S_max`` null): the axis has **insufficient data**;
* a channel is judged by F over windows of N updates (N = 30), ``failed`` needing
  ``FAILED_WINDOWS`` = 4 consecutive windows above eta^2_N (``channel_state``): a channel with
  fewer than 4 N = 120 updates (24 s at 5 Hz GNSS, 2 min at 1 Hz) could never be found failed,
  so it has insufficient data;
* the aiding units ``gnss`` / ``baro`` have insufficient data when any of their channels has.

``insufficient_data`` is a flag beside the state (never a fourth state): the state stays what
the statistics said, and the report says that they could not say much (docs/report-v1.md).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

#: consecutive windows above eta^2_N that make a channel ``failed`` (channel_state's k_failed)
FAILED_WINDOWS = 4

__all__ = ["FAILED_WINDOWS", "channel_needs", "mark_insufficient"]


def channel_needs(N: int) -> int:
    """Updates a channel needs before its window rule could find it failed (4 N)."""
    return FAILED_WINDOWS * N


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def mark_insufficient(
    sensors: Mapping[str, dict[str, Any]],
    channels: Mapping[str, dict[str, Any]],
    *,
    imu_axes: tuple[str, ...],
    window_s: float,
    N: int,
    duration_s: float,
) -> list[str]:
    """Set ``insufficient_data`` on every sensor, unit and channel entry; return the reasons.

    Parameters
    ----------
    sensors, channels : mapping
        The report's ``sensors`` and ``channels`` entries (changed in place).
    imu_axes : tuple of str
        The IMU axis names among ``sensors`` (the others are aiding units).
    window_s : float
        The F_S window [s].
    N : int
        The channel window [updates].
    duration_s : float
        The record's span [s], for the reason's words.

    Returns
    -------
    list of str
        One sentence per reason; empty when every statistic had its data.
    """
    reasons: list[str] = []
    short = duration_s < window_s
    lacking = []
    for name in imu_axes:
        entry = sensors.get(name)
        if entry is None:
            continue
        entry["insufficient_data"] = not _finite(entry.get("F_S_max"))
        if entry["insufficient_data"]:
            lacking.append(name)
    if lacking and short:
        reasons.append(
            f"record of {duration_s:.1f} s is shorter than the {window_s:.0f} s F_S window: "
            f"no sensor statistic ({', '.join(lacking)})"
        )
    elif lacking:
        reasons += [
            f"{name}: no {window_s:.0f} s F_S window with enough testable epochs"
            for name in lacking
        ]
    need = channel_needs(N)
    for name, entry in channels.items():
        n = entry.get("n_updates")
        entry["insufficient_data"] = not (_finite(n) and float(n) >= need)  # type: ignore[arg-type]
        if entry["insufficient_data"]:
            reasons.append(
                f"{name}: {n or 0} updates, fewer than the {need} ({FAILED_WINDOWS} windows of "
                f"N = {N}) its failed rule needs"
            )
    for unit, prefix in (("gnss", "gnss_"), ("baro", "baro_")):
        entry = sensors.get(unit)
        if entry is None:
            continue
        own = [c for c in channels if c.startswith(prefix)]
        entry["insufficient_data"] = (
            any(channels[c]["insufficient_data"] for c in own) if own else True
        )
    return reasons
