"""Figure time series of one analysis, stored compactly (encoding ``f32-zlib/1``).

Choice: one row per flight holding a (rows x columns) float32 matrix, zlib-compressed, with
the column names beside it. Rows are 1 s buckets of the filter's epochs: ``beta_*`` and
``beta_S_*`` keep the bucket *maximum* (a down-sampled figure can never hide a violation),
``bias_*`` the bucket mean of the smoothed sensor-error estimate, position the bucket's last
smoothed fix; the forward estimate and both estimates' sigma as bucket means; the windowed F
(per channel) and F_S (per sensor) as the bucket maximum of the windows ending in it. A 1 h
flight is 3 600 rows x 54 columns, about 0.8 MB before compression.
float32 keeps 7 significant digits (position to ~0.5 m, enough for a map figure); the report
JSON keeps the full-precision statistics.
"""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np

from navhealth.diagnostics.channels import window_means
from navhealth.diagnostics.sensors import sensor_series
from navhealth.sensor_model import SENSORS

ENCODING = "f32-zlib/1"
BUCKET_S = 1.0


def _reduce(values: np.ndarray, starts: np.ndarray, how: str) -> np.ndarray:
    out = np.full((len(starts), values.shape[1]), np.nan)
    ends = np.append(starts[1:], len(values))
    for b, (a, e) in enumerate(zip(starts, ends, strict=True)):
        block = values[a:e]
        fin = np.isfinite(block)
        if not fin.any():
            continue
        with np.errstate(all="ignore"):
            if how == "max":
                out[b] = np.where(fin.any(0), np.nanmax(np.where(fin, block, -np.inf), 0), np.nan)
            elif how == "mean":
                out[b] = np.where(fin.any(0), np.nanmean(np.where(fin, block, np.nan), 0), np.nan)
            else:
                out[b] = block[-1]
    return out


def build_series(report: Any) -> tuple[list[str], np.ndarray]:
    """Columns and the (rows, columns) matrix of a :class:`navhealth.cycle.Report`."""
    rec, sm = report.record, report.smoothed
    t = np.asarray(rec.t, float)
    if len(t) == 0:
        return ["t"], np.zeros((0, 1))
    bucket = np.floor((t - t[0]) / BUCKET_S).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, np.diff(bucket) != 0])
    n_s = len(SENSORS)
    cols = ["t"]
    parts = [t[starts][:, None]]
    cols += [f"beta_{c}" for c in rec.channels]
    parts.append(_reduce(np.asarray(rec.beta, float), starts, "max"))
    cols += [f"beta_S_{s}" for s in SENSORS]
    parts.append(_reduce(np.asarray(sm.beta_s[:, 9 : 9 + n_s], float), starts, "max"))
    cols += [f"bias_{s}" for s in SENSORS]
    parts.append(_reduce(np.asarray(sm.est[:, :n_s], float), starts, "mean"))
    cols += [f"est_f_{s}" for s in SENSORS]
    parts.append(_reduce(np.asarray(rec.est[:, :n_s], float), starts, "mean"))
    cols += [f"sigma_f_{s}" for s in SENSORS]
    parts.append(_reduce(np.sqrt(np.asarray(rec.P_diag[:, 9 : 9 + n_s], float)), starts, "mean"))
    cols += [f"sigma_s_{s}" for s in SENSORS]
    parts.append(_reduce(np.sqrt(np.asarray(sm.P_smooth_diag[:, 9 : 9 + n_s])), starts, "mean"))
    # windowed statistics, placed in the bucket of their window's end (maximum per bucket)
    tol = report.tolerances
    F_S = np.full((len(starts), n_s), np.nan)
    for k in range(n_s):
        ser = sensor_series(
            sm.t, sm.beta_s[:, 9 + k], window_s=tol["window_s"], step_s=tol["step_s"]
        )
        _place_max(F_S[:, k], ser.t_grid, ser.F_s, t[0], starts, bucket)
    cols += [f"F_S_{s}" for s in SENSORS]
    parts.append(F_S)
    N = report.options.window
    F = np.full((len(starts), len(rec.channels)), np.nan)
    for j in range(len(rec.channels)):
        beta = np.asarray(rec.beta[:, j], float)
        ok = np.isfinite(beta)
        Fw = window_means(beta, N)
        _place_max(F[:, j], t[ok][N - 1 :: N][: len(Fw)], Fw, t[0], starts, bucket)
    cols += [f"F_{c}" for c in rec.channels]
    parts.append(F)
    cols += ["lat_deg", "lon_deg", "alt_m"]
    nav = np.asarray(sm.nav[:, :3], float)
    pos = np.column_stack([np.degrees(nav[:, 0]), np.degrees(nav[:, 1]), nav[:, 2]])
    parts.append(_reduce(pos, starts, "last"))
    return cols, np.column_stack(parts)


def _place_max(
    out: np.ndarray,
    tw: np.ndarray,
    values: np.ndarray,
    t0: float,
    starts: np.ndarray,
    bucket: np.ndarray,
) -> None:
    """out[b] = max of ``values`` whose time ``tw`` falls in bucket b (the epochs' buckets)."""
    if len(tw) == 0:
        return
    b = np.floor((np.asarray(tw, float) - t0) / BUCKET_S).astype(np.int64)
    row = np.searchsorted(bucket[starts], b)  # bucket number -> row
    row = np.clip(row, 0, len(starts) - 1)
    v = np.asarray(values, float)
    fin = np.isfinite(v)
    np.fmax.at(out, row[fin], v[fin])


def encode(matrix: np.ndarray) -> bytes:
    return zlib.compress(np.ascontiguousarray(matrix, dtype="<f4").tobytes(), 6)


def decode(data: bytes, columns: list[str], n_rows: int) -> dict[str, np.ndarray]:
    """Column name -> float32 array, from a stored row."""
    m = np.frombuffer(zlib.decompress(data), dtype="<f4").reshape(n_rows, len(columns))
    return {c: m[:, j] for j, c in enumerate(columns)}
