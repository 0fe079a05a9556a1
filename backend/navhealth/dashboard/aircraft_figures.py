"""The aircraft page's trend figures and prognosis sentences, in the page's language.

Each sensor point is drawn as :mod:`.point_states` decides (its own F_S level, its relation);
its hover text says the decision, its own level when that differs, the relation
("affected by accel_x", "secondary to accel_x") and the sensor model the flight was analysed
under ("model v2"); a vertical mark labelled with the new model stands where it changes. The
F_S tolerances are drawn on the F_S trend only: β_S max is a single-epoch maximum with no
tolerance of its own (a healthy flight's β_S max is routinely above the F_S lines), so drawing
them there would misstate it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from navhealth.fleet.model_marks import model_changes

from .aircraft_queries import prognosis_text
from .i18n import state_name, translator, word
from .point_states import Relation
from .sensor_outlook import BIAS_LIMIT_SIGMA
from .trend_figures import trend_figure

#: metric -> (i18n key of the title, i18n key of the y axis)
METRIC_TITLES = {
    "F_S_max": ("fig_fs_max", "ax_fs"),
    "beta_S_max": ("fig_beta_s_max", "ax_beta_s"),
    "identified.tau_s": ("fig_tau", "ax_tau"),
    "identified.sigma": ("fig_sigma", "ax_sigma"),
    "bias_mean": ("fig_bias", "ax_bias"),
    "F_max": ("fig_f_max", "ax_f"),
    "beta_max": ("fig_beta_max", "ax_beta"),
    "beta_exceed_fraction": ("fig_beta_exceed", "ax_fraction"),
}


def point_note(p: dict[str, Any], t: Callable[..., str], state: Callable[[str | None], str]) -> str:
    """The hover text of one sensor point after its flight's name."""
    parts = []
    rel: Relation | None = p.get("relation")
    if rel is not None:
        parts.append(t(rel.kind, other=rel.other))
    parts.append(t("decision_is", state=state(p.get("state"))))
    if p.get("insufficient"):
        parts.append(t("insufficient_data"))
    level = p.get("level")
    if level is not None and (level != p.get("state") or rel is not None):
        parts.append(
            t("fs_within") if level == "serviceable" else t("fs_beyond", level=state(level))
        )
    return " · ".join(parts)


def model_label(p: Mapping[str, Any], t: Callable[..., str], lang: str) -> str | None:
    """``model v2`` (an aircraft version), ``manifest model``, ``default model`` ... in the
    page's language, or None for a point with no model recorded."""
    if p.get("model_version") is not None:
        return t("model_v", n=p["model_version"])
    src = p.get("model_source")
    return word(lang, "msrc_", src) if src else None


def model_marks(
    pts: Sequence[Mapping[str, Any]], t: Callable[..., str], lang: str
) -> list[dict[str, Any]]:
    """Vertical marks where the model changes along a trend (``model v2`` from there)."""
    out = []
    for c in model_changes(pts):
        label = model_label(c, t, lang)
        out.append({"hours": c["flight_hours"], "kind": "model", "label": label or ""})
    return out


def relation_text(rel: Relation | None, t: Callable[..., str]) -> str:
    """``affected by accel_x`` / ``secondary to accel_x`` in the page's language, or ``""``."""
    return t(rel.kind, other=rel.other) if rel is not None else ""


def _with_model(note: str, p: Mapping[str, Any], t: Callable[..., str], lang: str) -> str:
    label = model_label(p, t, lang)
    return f"{note} · {label}" if label else note


def aircraft_figures(view: dict[str, Any], lang: str) -> None:
    """Add ``figures`` (metric -> figure dict) and ``prognosis_text`` to the aircraft view."""
    t = translator(lang)

    def state(s: str | None) -> str:
        return state_name(lang, s)

    names = {s: state(s) for s in ("serviceable", "degraded", "failed")}
    names["affected"] = t("affected_legend")
    names["insufficient"] = t("insufficient_data")
    xtitle = t("ax_flight_hours")

    def marker_labels(markers: list[dict[str, Any]]) -> list[dict[str, Any]]:
        return [
            {
                **m,
                "label": f"{t('replacement')}: {word(lang, 'kind_', m.get('unit'))} "
                f"{m.get('serial', '')}"
                if m["kind"] == "replacement"
                else t("maintenance"),
            }
            for m in markers
        ]

    for s in view["sensors"]:
        figs = {}
        marks = marker_labels(s["markers"])
        for metric, pts in s["series"].items():
            title, ytitle = METRIC_TITLES[metric]
            limits: list[tuple[str, float]] = []
            band = None
            log_y = metric in ("F_S_max", "beta_S_max")
            if metric == "F_S_max":
                limits = s["limits"]
            elif metric == "identified.tau_s" and s["tau_s"]:
                band = (s["tau_s"] / 2.0, s["tau_s"] * 2.0, t("band_tau"))
            elif metric == "bias_mean" and s["bias_sigma"]:
                b = BIAS_LIMIT_SIGMA * s["bias_sigma"]  # the bias prognosis's limit
                band = (-b, b, t("band_bias"))
            for p in pts:
                p["note"] = _with_model(point_note(p, t, state), p, t, lang)
            figs[metric] = trend_figure(
                pts,
                title=f"{s['sensor']}: {t(title)}",
                ytitle=t(ytitle),
                xtitle=xtitle,
                limits=limits,
                band=band,
                markers=marks + model_marks(pts, t, lang),
                state_names=names,
                log_y=log_y and all((p["value"] or 0) > 0 for p in pts),
            )
        s["figures"] = figs
        o = s["outlook"]
        s["prognosis_text"] = prognosis_text(o.chosen.prognosis, t, state, reason=o.chosen.reason)
        # which trend meets the limit first, and what the other one says
        crosses = o.chosen.prognosis.status in ("to_limit", "beyond")
        s["prognosis_from"] = t(f"prog_from_{o.chosen.statistic}") if crosses else ""
        other = o.bias if o.chosen.statistic == o.fs.statistic else o.fs
        s["prognosis_other"] = (
            f"{t('stat_' + other.statistic)}: "
            f"{prognosis_text(other.prognosis, t, state, reason=other.reason)}"
        )
        s["relation_text"] = relation_text(s.get("relation"), t)
    for c in view["channels"]:
        lim = c["limits"]
        figs = {}
        for metric, pts in c["series"].items():
            title, ytitle = METRIC_TITLES[metric]
            limits = []
            if metric == "F_max" and "eta2_N" in lim:
                limits = [("failed", lim["eta2_N"])]
            elif metric == "beta_max" and "beta_gross" in lim:
                limits = [(t("glitch_limit"), lim["beta_gross"])]
            for p in pts:
                p["note"] = _with_model(state(p.get("state")), p, t, lang)
            figs[metric] = trend_figure(
                pts,
                title=f"{c['channel']}: {t(title)}",
                ytitle=t(ytitle),
                xtitle=xtitle,
                limits=limits,
                markers=marker_labels(c["markers"]) + model_marks(pts, t, lang),
                state_names=names,
            )
        c["figures"] = figs
