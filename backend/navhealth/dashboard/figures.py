"""Pure figure builders: flight series and trends -> plotly figure dicts (STYLE 10).

Nothing here draws or imports plotly: a figure is ``{"data": [...], "layout": {...}}``, which
plotly.js renders in the browser and ``plotly.io`` writes as HTML for ``analyze --plots``.
Colours come with text (legends, state names), never colour alone.
"""

from __future__ import annotations

import math
from typing import Any

Figure = dict[str, Any]

STATE_COLOURS = {"serviceable": "#2e7d32", "degraded": "#ef6c00", "failed": "#c62828"}
_UNITS = {"accel": ("m/s²", 1.0), "gyro": ("°/h", 180.0 / math.pi * 3600.0)}


def _layout(title: str, ytitle: str, **extra: Any) -> dict[str, Any]:
    return {
        "title": {"text": title},
        "xaxis": {"title": {"text": "time since start [s]"}},
        "yaxis": {"title": {"text": ytitle}},
        "legend": {"orientation": "h"},
        "margin": {"l": 60, "r": 20, "t": 50, "b": 50},
        **extra,
    }


def error_gap(a: float | None, b: float | None) -> float | None:
    """``a - b`` (never negative) as an error bar's length, ``None`` when either is missing."""
    return None if a is None or b is None else max(0.0, a - b)


def _scaled(values: list[float | None], k: float) -> list[float | None]:
    return [None if v is None else v * k for v in values]


def _hline(y: float, name: str, colour: str, x0: float, x1: float) -> dict[str, Any]:
    return {
        "type": "scatter",
        "mode": "lines",
        "x": [x0, x1],
        "y": [y, y],
        "name": name,
        "line": {"dash": "dash", "color": colour, "width": 1},
    }


def sensor_estimate_figure(series: dict[str, Any], sensor: str) -> Figure:
    """Forward vs smoothed estimate of one sensor's error with +-sigma bands (paper Fig. 3)."""
    s = series["sensors"][sensor]
    unit, k = _UNITS[sensor.split("_")[0]]
    t = series["t"]
    data = []
    for key, sig, name, colour in (
        ("est_f", "sigma_f", "forward (filtered)", "rgb(21,101,192)"),
        ("est_s", "sigma_s", "smoothed", "rgb(106,27,154)"),
        ("prior_band", None, "a-priori model", "rgb(120,144,156)"),
    ):
        if key == "prior_band":
            band = s.get("prior_band_sigma")
            if band is None or not t:
                continue
            b = band * k
            data.append(
                {
                    "type": "scatter",
                    "mode": "lines",
                    "x": [t[0], t[-1], t[-1], t[0], t[0]],
                    "y": [b, b, -b, -b, b],
                    "fill": "toself",
                    "fillcolor": "rgba(120,144,156,0.12)",
                    "line": {"width": 0},
                    "hoverinfo": "skip",
                    "name": "a-priori ±σ",
                }
            )
            continue
        if s.get(key) is None:
            continue
        est = _scaled(s[key], k)
        if s.get(sig) is not None:
            sg = _scaled(s[sig], k)
            upper = [
                None if e is None or q is None else e + q for e, q in zip(est, sg, strict=True)
            ]
            lower = [
                None if e is None or q is None else e - q for e, q in zip(est, sg, strict=True)
            ]
            data.append(
                {
                    "type": "scatter",
                    "mode": "lines",
                    "x": t,
                    "y": upper,
                    "showlegend": False,
                    "line": {"width": 0},
                    "hoverinfo": "skip",
                    "name": f"{name} +σ",
                }
            )
            data.append(
                {
                    "type": "scatter",
                    "mode": "lines",
                    "x": t,
                    "y": lower,
                    "fill": "tonexty",
                    "fillcolor": colour.replace("rgb", "rgba").replace(")", ",0.15)"),
                    "line": {"width": 0},
                    "hoverinfo": "skip",
                    "name": f"{name} ±σ",
                }
            )
        data.append(
            {
                "type": "scatter",
                "mode": "lines",
                "x": t,
                "y": est,
                "name": s.get(f"{key}_label", name),
                "line": {"color": colour},
            }
        )
    title = f"{sensor}: error estimate ({s['state']})"
    shapes: list[dict[str, Any]] = []
    notes: list[dict[str, Any]] = []
    # first violation (dotted) and the onset estimate (dashed), each labelled: not colour alone
    for key, label, dash in (("first_violation_s", "first violation", "dot"),
                             ("onset_s", "onset (est.)", "dash")):  # fmt: skip
        x = s.get(key)
        if x is None:
            continue
        shapes.append(
            {
                "type": "line",
                "name": label,
                "x0": x,
                "x1": x,
                "yref": "paper",
                "y0": 0,
                "y1": 1,
                "line": {"color": STATE_COLOURS["failed"], "dash": dash, "width": 1},
            }
        )
        notes.append(
            {
                "x": x,
                "y": 1.0 if key == "first_violation_s" else 0.92,
                "yref": "paper",
                "text": f"{label} {x:.0f} s",
                "showarrow": False,
                "xanchor": "left" if key == "first_violation_s" else "right",
                "font": {"size": 10},
            }
        )
    layout = _layout(title, f"error [{unit}]", shapes=shapes)
    if notes:
        layout["annotations"] = notes
    return {"data": data, "layout": layout}


def sensor_statistic_figure(series: dict[str, Any], sensor: str) -> Figure:
    """beta_S and windowed F_S of one sensor with its calibrated thresholds."""
    s = series["sensors"][sensor]
    thr = s["thresholds"]
    tb, tf = s["beta_S"]["t"], s["F_S"]["t"]
    x0 = min(tb[:1] + tf[:1], default=0.0)
    x1 = max(tb[-1:] + tf[-1:], default=1.0)
    data = [
        {
            "type": "scatter",
            "mode": "lines",
            "x": tb,
            "y": s["beta_S"]["v"],
            "name": "β_S (max per bin)",
            "line": {"color": "#90a4ae", "width": 1},
        },
        {
            "type": "scatter",
            "mode": "lines" if len(tf) > 1 else "markers",
            "x": tf,
            "y": s["F_S"]["v"],
            "name": "F_S (window)" if len(tf) > 1 else "F_S max (window)",
            "line": {"color": "#1565c0"},
            "marker": {"symbol": "diamond", "size": 10, "color": "#1565c0"},
        },
        _hline(
            thr["degraded"],
            f"degraded tolerance {thr['degraded']:.3g}",
            STATE_COLOURS["degraded"],
            x0,
            x1,
        ),
        _hline(
            thr["failed"], f"failed tolerance {thr['failed']:.3g}", STATE_COLOURS["failed"], x0, x1
        ),
    ]
    layout = _layout(
        f"{sensor}: backward statistics ({s['state']})",
        "β_S, F_S",
        yaxis={"title": {"text": "β_S, F_S (log)"}, "type": "log"},
    )
    return {"data": data, "layout": layout}


def channel_statistic_figure(series: dict[str, Any], channel: str) -> Figure:
    """beta and F of one forward channel with gamma^2, eta^2_N and the glitches (paper Fig. 4)."""
    c = series["channels"][channel]
    tb = c["beta"]["t"]
    x0, x1 = (tb[0], tb[-1]) if tb else (0.0, 1.0)
    data = [
        {
            "type": "scatter",
            "mode": "lines",
            "x": tb,
            "y": c["beta"]["v"],
            "name": "β (max per bin)",
            "line": {"color": "#90a4ae", "width": 1},
        },
        _hline(c["gamma2"], f"γ² = {c['gamma2']:.3f}", STATE_COLOURS["degraded"], x0, x1),
        _hline(c["eta2"], f"η²_N = {c['eta2']:.3f}", STATE_COLOURS["failed"], x0, x1),
    ]
    if c["F"]["t"]:
        data.insert(
            1,
            {
                "type": "scatter",
                "mode": "lines+markers",
                "x": c["F"]["t"],
                "y": c["F"]["v"],
                "name": f"F (N = {c['N']})",
                "line": {"color": "#1565c0"},
                "marker": {"size": 3},
            },
        )
    if c.get("beta_gross") is not None:
        data.append(_hline(c["beta_gross"], f"β_gross = {c['beta_gross']:.1f}", "#6d4c41", x0, x1))
    if c["glitches"]:
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "name": "glitch (β > β_gross)",
                "x": [g["t_s"] for g in c["glitches"]],
                "y": [g["beta"] for g in c["glitches"]],
                "marker": {"symbol": "x", "size": 8, "color": STATE_COLOURS["failed"]},
            }
        )
    layout = _layout(
        f"{channel}: forward statistics ({c['state']})",
        "β, F",
        yaxis={"title": {"text": "β, F (log)"}, "type": "log"},
    )
    return {"data": data, "layout": layout}


def correlation_figure(series: dict[str, Any], sensor: str) -> Figure:
    """Empirical, a-priori and identified correlation functions of one sensor (paper Fig. 5)."""
    s = series["sensors"][sensor]
    unit, k = _UNITS[sensor.split("_")[0]]
    data: list[dict[str, Any]] = []
    acf = s.get("acf")
    lag_max = 3.0 * s["prior"]["tau_s"]
    if acf:
        lags = [m * acf["dt_s"] for m in range(len(acf["r"]))]
        lag_max = max(lags[-1], 1.0) if lags else lag_max
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "x": lags,
                "y": [r * k * k for r in acf["r"]],
                "name": "empirical R̂(τ)",
            }
        )
    grid = [lag_max * i / 200 for i in range(201)]
    for label, p, dash in (
        ("a-priori model", s["prior"], "dash"),
        ("identified", s.get("identified"), "solid"),
    ):
        if p and p.get("tau_s") and p.get("sigma"):
            data.append(
                {
                    "type": "scatter",
                    "mode": "lines",
                    "x": grid,
                    "name": f"{label}: τ = {p['tau_s']:.0f} s",
                    "y": [(p["sigma"] * k) ** 2 * math.exp(-g / p["tau_s"]) for g in grid],
                    "line": {"dash": dash},
                }
            )
    layout = _layout(f"{sensor}: correlation function", f"R(τ) [({unit})²]")
    layout["xaxis"] = {"title": {"text": "lag τ [s]"}}
    return {"data": data, "layout": layout}


def flight_figures(series: dict[str, Any]) -> dict[str, Figure]:
    """All figures of one flight, keyed by a file-friendly name."""
    figs: dict[str, Figure] = {}
    for sensor in series["sensors"]:
        figs[f"estimate_{sensor}"] = sensor_estimate_figure(series, sensor)
        figs[f"statistics_{sensor}"] = sensor_statistic_figure(series, sensor)
        figs[f"correlation_{sensor}"] = correlation_figure(series, sensor)
    for channel in series["channels"]:
        figs[f"channel_{channel}"] = channel_statistic_figure(series, channel)
    return figs


def _finite_points(t: list[Any], v: list[Any]) -> tuple[list[float], list[float]]:
    """The (t, v) pairs where both are finite numbers."""
    pts = [
        (a, b)
        for a, b in zip(t, v, strict=False)
        if a is not None and b is not None and math.isfinite(a) and math.isfinite(b)
    ]
    return [a for a, _ in pts], [b for _, b in pts]


def series_from_stored(columns: dict[str, Any], report: dict[str, Any]) -> dict[str, Any]:
    """The figure input of :func:`flight_figures` from what the service stores for a flight.

    ``columns`` are the decoded 1 s series of ``navhealth.flights.series`` (``t``,
    ``beta_<channel>`` and ``beta_S_<sensor>`` as per-second maxima, ``bias_<sensor>`` the
    smoothed mean per second) as lists; ``report`` is the flight's ``navhealth.report/1``.
    The forward estimate and the estimates' σ are not stored: the estimate figure shows the
    smoothed estimate with the a-priori ±σ band of the model used, the F_S figure the maximum
    windowed F_S at its time (from the report's evidence).
    """
    t = list(columns.get("t") or [])
    t0 = t[0] if t else 0.0
    rel = [None if v is None else v - t0 for v in t]
    model = report.get("model_used") or {}
    tol = report.get("tolerances") or {}
    sens_tol = ((tol.get("sensors") or {}).get("sensors")) or {}
    out: dict[str, Any] = {"t": rel, "sensors": {}, "channels": {}}
    for name, entry in (report.get("sensors") or {}).items():
        if f"beta_S_{name}" not in columns:
            continue
        kind, ax = name.split("_")
        axis = (model.get(kind) or {}).get(ax) or {}
        thr = sens_tol.get(name) or {}
        f_t, f_v = [], []
        for ev in entry.get("evidence") or []:
            if ev.get("statistic") == "F_S" and ev.get("t_s") is not None:
                f_t, f_v = [ev["t_s"]], [ev["value"]]
        if not f_t and entry.get("F_S_max") is not None:
            f_t, f_v = [entry.get("first_violation_s") or 0.0], [entry["F_S_max"]]
        if f"F_S_{name}" in columns:  # stored since the series carry the windowed F_S
            f_t, f_v = _finite_points(rel, columns[f"F_S_{name}"])
        s: dict[str, Any] = {
            "est_s": columns.get(f"bias_{name}"),
            "est_s_label": "smoothed (mean per s)",
            "prior_band_sigma": axis.get("bias_sigma"),
            "beta_S": {"t": rel, "v": list(columns[f"beta_S_{name}"])},
            "F_S": {"t": f_t, "v": f_v},
            "thresholds": {
                "degraded": thr.get(
                    "degraded", (entry.get("tolerances") or {}).get("F_S_degraded")
                ),
                "failed": thr.get("failed", (entry.get("tolerances") or {}).get("F_S_failed")),
            },
            "prior": {"tau_s": axis.get("tau_s") or 300.0, "sigma": axis.get("bias_sigma")},
            "state": entry.get("state"),
            "first_violation_s": entry.get("first_violation_s"),
            "onset_s": entry.get("onset_s"),
        }
        if f"est_f_{name}" in columns:
            s["est_f"] = columns[f"est_f_{name}"]
            s["sigma_f"] = columns[f"sigma_f_{name}"]
            s["sigma_s"] = columns[f"sigma_s_{name}"]
        acf = entry.get("acf")
        if acf and acf.get("r"):
            s["acf"] = {"dt_s": acf["dt_s"], "r": acf["r"]}
        ident = entry.get("identified")
        if isinstance(ident, dict) and ident.get("tau_s"):
            s["identified"] = {"tau_s": ident["tau_s"], "sigma": ident.get("sigma")}
        out["sensors"][name] = s
    for name, entry in (report.get("channels") or {}).items():
        if f"beta_{name}" not in columns:
            continue
        ct = entry.get("tolerances") or tol
        out["channels"][name] = {
            "beta": {"t": rel, "v": list(columns[f"beta_{name}"])},
            "F": (
                dict(zip(("t", "v"), _finite_points(rel, columns[f"F_{name}"]), strict=True))
                if f"F_{name}" in columns
                else {"t": [], "v": []}
            ),
            "gamma2": ct.get("gamma2", tol.get("gamma2")),
            "eta2": ct.get("eta2_N", tol.get("eta2_N")),
            "beta_gross": ct.get("beta_gross", tol.get("beta_gross")),
            "N": ct.get("N", tol.get("N")),
            "glitches": [g for g in report.get("glitches") or [] if g.get("channel") == name],
            "state": entry.get("state"),
        }
    return out
