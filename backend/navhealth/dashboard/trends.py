"""Trend arithmetic of the dashboard (pure): down-sampling, prognosis, trend glyphs.

* :func:`downsample` reduces a per-flight series to about ``max_points`` by keeping each
  bucket's minimum and maximum, and **every** point beyond a tolerance, so a reduction can
  never hide a violation (STYLE §10).
* :func:`prognosis` (from :mod:`navhealth.diagnostics.prognosis`, the one degradation model
  of the CLI, the service and the validation) fits a straight line to the recent flights of the
  current trend segment and gives the hours to the next tolerance with its 95 % inverse-
  regression interval, "no trend" when the slope is not significant, "too few" otherwise.
* :func:`sparkline` gives the points of a small SVG polyline (the fleet page's glyph).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from navhealth.diagnostics.prognosis import Prognosis, bias_prognosis, prognosis

__all__ = [
    "Prognosis",
    "bias_prognosis",
    "downsample",
    "format_hours",
    "prognosis",
    "segment_start",
    "sparkline",
]


def downsample(
    y: Sequence[float | None],
    *,
    max_points: int,
    lo: float | None = None,
    hi: float | None = None,
) -> list[int]:
    """Indices of the points to draw: bucket min and max, ends, and every point beyond a limit.

    Parameters
    ----------
    y : sequence of float or None
        The series in drawing order (None or NaN: no value, never kept for its own sake).
    max_points : int
        Approximate budget of ordinary points (two per bucket); points beyond ``lo``/``hi``
        come on top of it, all of them.
    lo, hi : float, optional
        The tolerance band; a point with ``y < lo`` or ``y > hi`` is always kept.

    Returns
    -------
    list of int
        Sorted, unique indices into ``y``.
    """
    if max_points < 2:
        raise ValueError(f"max_points must be >= 2, got {max_points}")
    n = len(y)
    if n <= max_points:
        return list(range(n))
    v = np.array([np.nan if x is None else float(x) for x in y], dtype=float)
    keep = {0, n - 1}
    fin = np.isfinite(v)
    beyond = np.zeros(n, dtype=bool)
    if hi is not None:
        beyond |= fin & (v > hi)
    if lo is not None:
        beyond |= fin & (v < lo)
    keep.update(np.flatnonzero(beyond).tolist())
    n_buckets = max(1, max_points // 2)
    edges = np.linspace(0, n, n_buckets + 1).astype(int)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        seg = v[a:b]
        ok = np.isfinite(seg)
        if not ok.any():
            continue
        keep.add(a + int(np.argmax(np.where(ok, seg, -np.inf))))
        keep.add(a + int(np.argmin(np.where(ok, seg, np.inf))))
    return sorted(keep)


def segment_start(hours: Sequence[float], breaks: Sequence[float]) -> int:
    """Index of the first point of the current trend segment.

    ``breaks`` are the flight-hour positions of sensor replacements; the segment starts at
    the first point at or after the latest break (0 without breaks).
    """
    if not breaks or not hours:
        return 0
    last = max(breaks)
    for i, h in enumerate(hours):
        if h >= last:
            return i
    return len(hours)


def sparkline(values: Sequence[float | None], *, width: float = 80, height: float = 18) -> str:
    """SVG polyline ``points`` of ``values`` scaled into ``width`` x ``height`` (y up).

    Missing values are skipped; a flat or single-point series is drawn at mid-height.
    """
    pts = [(i, float(v)) for i, v in enumerate(values) if v is not None and math.isfinite(v)]
    if not pts:
        return ""
    n = len(values)
    vs = [v for _, v in pts]
    vmin, vmax = min(vs), max(vs)
    span = vmax - vmin
    out = []
    for i, v in pts:
        x = width * (i / (n - 1) if n > 1 else 0.5)
        y = height / 2 if span <= 0 else height - 1 - (height - 2) * (v - vmin) / span
        out.append(f"{x:.1f},{y:.1f}")
    return " ".join(out)


def format_hours(h: float) -> str:
    """Flight hours as a prognosis states them: whole hours from 10 h, one decimal below."""
    return f"{h:.0f}" if h >= 10 else f"{h:.1f}"
