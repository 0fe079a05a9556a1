"""Pure builders of trend figures over flights (aircraft page) as plotly figure dicts.

A trend is a list of per-flight points (``flight_hours``, ``value``, ``state``, ``flight_id``,
optionally ``lo``/``hi`` for an interval, ``drawn`` for what the point is drawn as and
``note`` for its hover text). The figure draws the down-sampled points (every point beyond a
tolerance, and every point not drawn serviceable, kept:
:func:`navhealth.dashboard.trends.downsample`), one trace per drawn category so that the
legend names it in words (colour and marker shape both differ): the three states, and
``affected`` for a point the decision explained by another sensor (:mod:`.point_states`),
tolerances as horizontal line shapes with a text label, and sensor-replacement and
maintenance-action markers as vertical lines with a label.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from .figures import STATE_COLOURS, Figure, error_gap
from .trends import downsample

STATE_SYMBOLS = {
    "serviceable": "circle",
    "degraded": "square",
    "failed": "x",
    "affected": "diamond-open",
    "insufficient": "circle-open",
    None: "circle-open",
}
#: a point the decision explained by another sensor: neither green nor a state's colour
AFFECTED_COLOUR = "#6a1b9a"
INSUFFICIENT_COLOUR = "#78909c"
CATEGORY_ORDER = ("serviceable", "degraded", "failed", "affected", "insufficient", None)
CATEGORY_COLOURS = {"affected": AFFECTED_COLOUR, "insufficient": INSUFFICIENT_COLOUR}
MARKER_COLOURS = {"replacement": "#37474f", "maintenance": "#00838f", "model": "#5e35b1"}
MARKER_DASHES = {"replacement": "solid", "maintenance": "dashdot", "model": "dot"}


def trend_figure(
    points: Sequence[Mapping[str, Any]],
    *,
    title: str,
    ytitle: str,
    limits: Sequence[tuple[str, float]] = (),
    band: tuple[float, float, str] | None = None,
    markers: Sequence[Mapping[str, Any]] = (),
    state_names: Mapping[str, str] | None = None,
    max_points: int = 400,
    log_y: bool = False,
    xtitle: str = "flight hours",
) -> Figure:
    """One statistic over flights.

    Parameters
    ----------
    points : sequence of mapping
        ``{"flight_hours", "value", "state", "flight_id"}`` in flight order; ``lo``/``hi``
        (optional) draw an interval as error bars; ``drawn`` (optional, else ``state``) is
        the category the point is drawn in, ``note`` (optional) its hover text after the
        flight's name (else the category's name).
    limits : sequence of (name, value)
        Upper tolerances (``degraded``, ``failed`` ...): a dashed line each; points above the
        lowest one are all kept by the down-sampling.
    band : (lo, hi, label), optional
        A tolerance band (e.g. ±3σ of the model's bias): shaded, points outside all kept.
    markers : sequence of mapping
        ``{"hours", "kind": "replacement" | "maintenance" | "model", "label"}``: vertical
        lines (``model``: the sensor model the flights are analysed under changes there).
    state_names : mapping, optional
        Legend names of the categories (the three states and ``affected``, in the page's
        language); the key otherwise.
    max_points : int
        Budget of ordinary points after down-sampling.
    """
    names = dict(state_names or {})
    hi_lim = min((v for _, v in limits if v is not None), default=None)
    lo_b, hi_b = (band[0], band[1]) if band else (None, None)
    hi_all = min([x for x in (hi_lim, hi_b) if x is not None], default=None)
    values = [p.get("value") for p in points]
    keep = downsample(values, max_points=max_points, lo=lo_b, hi=hi_all)
    flagged = [
        i for i, p in enumerate(points) if _category(p) not in ("serviceable", "insufficient", None)
    ]
    if flagged and len(keep) < len(points):  # a flagged flight is never down-sampled away
        keep = sorted(set(keep).union(flagged))
    if len(keep) == len(points):  # nothing dropped (the indices are sorted and unique)
        kept = list(points)
    else:
        kept = [points[i] for i in keep]
        values = [values[i] for i in keep]
    data: list[dict[str, Any]] = [
        {
            "type": "scatter",
            "mode": "lines",
            "x": [p.get("flight_hours") for p in kept],
            "y": values,
            "name": "trend",
            "showlegend": False,
            "hoverinfo": "skip",
            "line": {"color": "#b0bec5", "width": 1},
        }
    ]
    by_state: dict[Any, list[Mapping[str, Any]]] = {}
    for p in kept:
        st = _category(p)
        group = by_state.get(st)
        if group is None:
            group = by_state[st] = []
        group.append(p)
    for state in CATEGORY_ORDER:
        group = by_state.get(state)
        if not group:
            continue
        label = names.get(state or "", state or "—")
        colour = CATEGORY_COLOURS.get(state or "") or STATE_COLOURS.get(state or "")
        trace: dict[str, Any] = {
            "type": "scatter",
            "mode": "markers",
            "x": [p.get("flight_hours") for p in group],
            "y": [p.get("value") for p in group],
            "text": [f"{p.get('flight_id', '')}: {p.get('note') or label}" for p in group],
            "customdata": [p.get("flight") for p in group],
            "name": label,
            "marker": {
                "color": colour or "#607d8b",
                "symbol": STATE_SYMBOLS.get(state, "circle"),
                "size": 9 if state == "affected" else 8,
            },
            "hovertemplate": "%{text}<br>%{y:.4g}<extra></extra>",
        }
        if any(p.get("lo") is not None or p.get("hi") is not None for p in group):
            trace["error_y"] = {
                "type": "data",
                "symmetric": False,
                "array": [error_gap(p.get("hi"), p.get("value")) for p in group],
                "arrayminus": [error_gap(p.get("value"), p.get("lo")) for p in group],
                "color": "#78909c",
                "thickness": 1,
            }
        data.append(trace)
    shapes: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    for name, value in limits:
        if value is None:
            continue
        colour = STATE_COLOURS.get(name, "#6d4c41")
        shapes.append(
            {
                "type": "line",
                "name": f"tolerance {name}",
                "xref": "paper",
                "x0": 0,
                "x1": 1,
                "y0": value,
                "y1": value,
                "line": {"color": colour, "dash": "dash", "width": 1.5},
            }
        )
        annotations.append(
            {
                "xref": "paper",
                "x": 1,
                "xanchor": "right",
                # on a log axis plotly places annotations at log10 of the value
                "y": math.log10(value) if log_y and value > 0 else value,
                "yanchor": "bottom",
                "text": f"{names.get(name, name)} {value:.3g}",
                "showarrow": False,
                "font": {"color": colour, "size": 11},
            }
        )
    if band is not None:
        shapes.append(
            {
                "type": "rect",
                "name": f"tolerance band {band[2]}",
                "xref": "paper",
                "x0": 0,
                "x1": 1,
                "y0": band[0],
                "y1": band[1],
                "fillcolor": "rgba(46,125,50,0.08)",
                "line": {"color": STATE_COLOURS["serviceable"], "dash": "dot", "width": 1},
                "layer": "below",
            }
        )
        annotations.append(
            {
                "xref": "paper",
                "x": 0,
                "xanchor": "left",
                "y": band[1],
                "yanchor": "bottom",
                "text": band[2],
                "showarrow": False,
                "font": {"color": STATE_COLOURS["serviceable"], "size": 11},
            }
        )
    for m in markers:
        colour = MARKER_COLOURS.get(str(m.get("kind")), "#37474f")
        shapes.append(
            {
                "type": "line",
                "name": str(m.get("kind")),
                "x0": m["hours"],
                "x1": m["hours"],
                "yref": "paper",
                "y0": 0,
                "y1": 1,
                "line": {
                    "color": colour,
                    "width": 2,
                    "dash": MARKER_DASHES.get(str(m.get("kind")), "dashdot"),
                },
            }
        )
        annotations.append(
            {
                "x": m["hours"],
                "yref": "paper",
                "y": 1,
                "yanchor": "bottom",
                "text": str(m.get("label", m.get("kind"))),
                "showarrow": False,
                "font": {"color": colour, "size": 10},
            }
        )
    layout = {
        "title": {"text": title, "font": {"size": 14}},
        "xaxis": {"title": {"text": xtitle}, "zeroline": False},
        "yaxis": {"title": {"text": ytitle}, "type": "log" if log_y else "linear"},
        "legend": {"orientation": "h", "y": -0.25},
        "margin": {"l": 60, "r": 20, "t": 40, "b": 50},
        "height": 280,
        "shapes": shapes,
        "annotations": annotations,
    }
    return {"data": data, "layout": layout}


def _category(p: Mapping[str, Any]) -> str | None:
    return p["drawn"] if "drawn" in p else p.get("state")
