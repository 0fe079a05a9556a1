"""Compact time series of one analysed flight, for figures (pure).

What the flight figures need (the paper's Fig. 3-5) is kept at a bounded number of points:
sensor error estimates (forward and smoothed, with their sigma) decimated by stride, beta and
F statistics reduced by *maximum per bucket* so that no exceedance can be hidden, and the
autocorrelation functions. The result is a dict of lists, JSON-ready, so the service can store
it beside the report and the dashboard can draw it without the flight's record.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from navhealth.diagnostics.channels import GAMMA2, eta2, window_means
from navhealth.diagnostics.sensors import sensor_series
from navhealth.estimation import I_SENSORS
from navhealth.sensor_model import SENSORS

if TYPE_CHECKING:
    from navhealth.cycle import Report

SERIES_SCHEMA = "navhealth.flight-series/1"


def bucket_max(t: np.ndarray, x: np.ndarray, n: int) -> tuple[list[float], list[float | None]]:
    """Reduce (t, x) to at most ``n`` points, keeping each bucket's maximum (NaN ignored)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if len(t) <= n:
        return t.tolist(), [None if not math.isfinite(v) else float(v) for v in x]
    edges = np.linspace(0, len(t), n + 1).astype(int)
    tt: list[float] = []
    xx: list[float | None] = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        seg = x[a:b]
        fin = np.isfinite(seg)
        if fin.any():
            k = a + int(np.argmax(np.where(fin, seg, -np.inf)))
            tt.append(float(t[k]))
            xx.append(float(x[k]))
        else:
            tt.append(float(t[a]))
            xx.append(None)
    return tt, xx


def _stride(n: int, max_points: int) -> slice:
    return slice(None, None, max(1, int(math.ceil(n / max_points))))


def _clean(a: np.ndarray) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in np.asarray(a, dtype=float)]


def flight_series(report: Report, *, max_points: int = 1500) -> dict[str, Any]:
    """The figure data of one analysed flight (see module docstring)."""
    rec, sm, doc = report.record, report.smoothed, report.sensors
    sl = _stride(rec.n_epochs, max_points)
    t = rec.t[sl]
    tol = report.tolerances
    out: dict[str, Any] = {"schema": SERIES_SCHEMA, "t": _clean(t), "sensors": {}, "channels": {}}
    for s, name in enumerate(SENSORS):
        k = I_SENSORS + s
        ser = sensor_series(sm.t, sm.beta_s[:, k], window_s=tol["window_s"], step_s=tol["step_s"])
        tb, bb = bucket_max(sm.t, sm.beta_s[:, k], max_points)
        tg, fg = bucket_max(ser.t_grid, ser.F_s, max_points)
        axis = report.model.axis(name)
        entry: dict[str, Any] = {
            "est_f": _clean(rec.est[sl, s]),
            "est_s": _clean(sm.est[sl, s]),
            "sigma_f": _clean(np.sqrt(rec.P_diag[sl, k])),
            "sigma_s": _clean(np.sqrt(sm.P_smooth_diag[sl, k])),
            "beta_S": {"t": tb, "v": bb},
            "F_S": {"t": tg, "v": fg},
            "thresholds": tol["sensors"][name],
            "prior": {"tau_s": axis.tau_s, "sigma": axis.bias_sigma},
            "state": doc[name]["state"],
            "first_violation_s": doc[name].get("first_violation_s"),
            "onset_s": doc[name].get("onset_s"),
        }
        acf = doc[name].get("acf")
        if acf:
            entry["acf"] = {"dt_s": acf["dt_s"], "r": acf["r"]}
        ident = doc[name].get("identified")
        if ident:
            entry["identified"] = {"tau_s": ident["tau_s"], "sigma": ident["sigma"]}
        out["sensors"][name] = entry
    N = report.options.window
    for j, name in enumerate(rec.channels):
        if name not in report.channels:
            continue
        beta = rec.beta[:, j]
        ok = np.isfinite(beta)
        tb, bb = bucket_max(rec.t, beta, max_points)
        F = window_means(beta, N)
        tw = rec.t[ok][N - 1 :: N][: len(F)]
        tf, ff = bucket_max(tw, F, max_points)
        out["channels"][name] = {
            "beta": {"t": tb, "v": bb},
            "F": {"t": tf, "v": ff},
            "gamma2": GAMMA2,
            "eta2": eta2(N, report.options.tolerance_rule),
            "N": N,
            "glitches": [g for g in report.glitches if g["channel"] == name],
            "state": report.channels[name]["state"],
        }
    return out
