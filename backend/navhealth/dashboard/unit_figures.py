"""Pure builders of the unit page's figures (plotly figure dicts): one sensor's tau over the
unit's flights with the pooled estimate and its 95 % band, and the pooled likelihood curve
with the prior, the estimate and the adopted value marked.

Both axes of tau are logarithmic, so every band and marker line is a trace in data
coordinates (plotly places shapes and annotations on a log axis at log10 of the value).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from navhealth.identification.likelihood import DROP_95

from .figures import Figure, error_gap

PRIOR_COLOUR = "#78909c"
POOLED_COLOUR = "#1565c0"
ADOPTED_COLOUR = "#5e35b1"
FLIGHT_COLOUR = "#37474f"

Words = Callable[..., str]


def _line(x: list[float], y: list[float], name: str, colour: str, dash: str) -> dict[str, Any]:
    return {
        "type": "scatter",
        "mode": "lines",
        "x": x,
        "y": y,
        "name": name,
        "line": {"color": colour, "dash": dash, "width": 2},
        "hovertemplate": f"{name}: %{{y:.4g}}<extra></extra>",
    }


def _layout(title: str, xtitle: str, ytitle: str, *, log_x: bool, log_y: bool) -> dict[str, Any]:
    return {
        "title": {"text": title, "font": {"size": 14}},
        "xaxis": {"title": {"text": xtitle}, "type": "log" if log_x else "linear"},
        "yaxis": {"title": {"text": ytitle}, "type": "log" if log_y else "linear"},
        "legend": {"orientation": "h", "y": -0.3},
        "margin": {"l": 60, "r": 20, "t": 40, "b": 50},
        "height": 300,
    }


def tau_flights_figure(
    points: Sequence[Mapping[str, Any]],
    *,
    sensor: str,
    prior_tau_s: float,
    pooled: Mapping[str, Any],
    adopted: Mapping[str, Any] | None,
    t: Words,
) -> Figure:
    """Each flight's tau with its 95 % interval over flight hours; the pooled estimate, its
    interval as a band, the prior and the adopted value as lines across the flights."""
    xs = [float(p["flight_hours"]) for p in points] or [0.0]
    x = [min(xs), max(xs) if max(xs) > min(xs) else min(xs) + 1.0]
    data: list[dict[str, Any]] = []
    lo, hi = (pooled.get("tau_ci_s") or [None, None])[:2]
    if pooled.get("tau_s") is not None and lo is not None:
        top = hi if hi is not None else pooled["tau_s"] * 10.0
        data.append(
            {
                "type": "scatter",
                "mode": "lines",
                "x": [x[0], x[1], x[1], x[0], x[0]],
                "y": [lo, lo, top, top, lo],
                "fill": "toself",
                "fillcolor": "rgba(21,101,192,0.12)",
                "line": {"width": 0},
                "name": t("pooled_band"),
                "hoverinfo": "skip",
            }
        )
    if points:
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "x": [p["flight_hours"] for p in points],
                "y": [p["value"] for p in points],
                "text": [str(p.get("flight_id", "")) for p in points],
                "customdata": [p.get("flight") for p in points],
                "name": t("tau_per_flight"),
                "marker": {"color": FLIGHT_COLOUR, "symbol": "circle", "size": 7},
                "error_y": {
                    "type": "data",
                    "symmetric": False,
                    "array": [error_gap(p.get("hi"), p["value"]) for p in points],
                    "arrayminus": [error_gap(p["value"], p.get("lo")) for p in points],
                    "color": "#90a4ae",
                    "thickness": 1,
                },
                "hovertemplate": "%{text}<br>τ %{y:.4g} s<extra></extra>",
            }
        )
    data.append(_line(x, [prior_tau_s, prior_tau_s], t("prior"), PRIOR_COLOUR, "dash"))
    if pooled.get("tau_s") is not None:
        tau = float(pooled["tau_s"])
        data.append(_line(x, [tau, tau], t("pooled_estimate"), POOLED_COLOUR, "solid"))
    if adopted:
        a = float(adopted["tau_s"])
        data.append(_line(x, [a, a], t("adopted_value"), ADOPTED_COLOUR, "dot"))
    layout = _layout(
        t("fig_tau_unit", sensor=sensor),
        t("ax_flight_hours"),
        t("ax_tau"),
        log_x=False,
        log_y=True,
    )
    return {"data": data, "layout": layout}


def pooled_curve_figure(
    pooled: Mapping[str, Any],
    *,
    sensor: str,
    prior_tau_s: float,
    adopted: Mapping[str, Any] | None,
    t: Words,
) -> Figure | None:
    """The pooled log-likelihood over tau relative to its maximum, with the 95 % drop line
    (-1.92), the prior, the estimate and the adopted value; ``None`` without a curve."""
    curve = pooled.get("curve")
    if not curve or not curve.get("taus_s"):
        return None
    taus = [float(v) for v in curve["taus_s"]]
    ll = [float(v) for v in curve["loglik"]]
    top = max(ll)
    rel = [v - top for v in ll]
    lowest = min(min(rel), -2.0 * DROP_95)
    span = [min(taus), max(taus)]
    data: list[dict[str, Any]] = [
        {
            "type": "scatter",
            "mode": "lines+markers",
            "x": taus,
            "y": rel,
            "name": t("pooled_curve", n=int(curve.get("n_records", 0))),
            "line": {"color": POOLED_COLOUR, "width": 2},
            "marker": {"size": 5},
            "hovertemplate": "τ %{x:.4g} s<br>Δ ln L %{y:.3g}<extra></extra>",
        },
        _line(span, [-DROP_95, -DROP_95], t("drop_95"), "#8d6e63", "dash"),
        _line([prior_tau_s, prior_tau_s], [lowest, 0.0], t("prior"), PRIOR_COLOUR, "dash"),
    ]
    if pooled.get("tau_s") is not None:
        tau = float(pooled["tau_s"])
        data.append(_line([tau, tau], [lowest, 0.0], t("pooled_estimate"), POOLED_COLOUR, "solid"))
    if adopted:
        a = float(adopted["tau_s"])
        data.append(_line([a, a], [lowest, 0.0], t("adopted_value"), ADOPTED_COLOUR, "dot"))
    layout = _layout(
        t("fig_pooled_curve", sensor=sensor), t("ax_tau"), t("ax_dloglik"), log_x=True, log_y=False
    )
    return {"data": data, "layout": layout}
