"""What a sensor-model change did, as the aircraft page says it (issue 15.4).

:func:`navhealth.fleet.model_effect.model_effects` gives, per model version, the flights
re-analysed under it against their analysis under the model before; this turns each comparison
into a headline (how many sensors' mean β_S moved closer to its nominal 1) and one table row
per sensor with the numbers, in the page's language.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from .i18n import word


def _model_name(version: int | None, source: str | None, t: Callable[..., str], lang: str) -> str:
    if version is not None:
        return t("model_v", n=version)
    return word(lang, "msrc_", source) if source else "—"


def effect_views(
    effects: Mapping[int, list[dict[str, Any]]], t: Callable[..., str], lang: str
) -> list[dict[str, Any]]:
    """One entry per comparison, newest version first: ``head`` (the sentence) and ``rows``
    (``sensor``, ``n``, ``beta_before``, ``beta_after``, ``closer`` text, ``fs_before``,
    ``fs_after``, ``fs`` text)."""
    out = []
    for version in sorted(effects, reverse=True):
        for comp in effects[version]:
            old = comp["compared_with"]
            rows, closer, judged = [], 0, 0
            for sensor, e in comp["sensors"].items():
                beta, fs = e["beta_S_mean"], e["F_S_max"]
                if e["closer_to_nominal"] is not None:
                    judged += 1
                    closer += bool(e["closer_to_nominal"])
                rows.append(
                    {
                        "sensor": sensor,
                        "n": max(beta["n_flights"], fs["n_flights"]),
                        "beta_before": beta["before"],
                        "beta_after": beta["after"],
                        "closer": "—"
                        if e["closer_to_nominal"] is None
                        else t("closer_yes" if e["closer_to_nominal"] else "closer_no"),
                        "closer_flag": e["closer_to_nominal"],
                        "fs_before": fs["before"],
                        "fs_after": fs["after"],
                        "fs": "—"
                        if e["F_S_max_lower"] is None
                        else t("fs_lower" if e["F_S_max_lower"] else "fs_not_lower"),
                    }
                )
            head = t(
                "effect_head",
                new=_model_name(version, "aircraft", t, lang),
                old=_model_name(old.get("model_version"), old.get("model_source"), t, lang),
                flights=t("n_flights", n=comp["n_flights"]),
                closer=closer,
                n=judged,
            )
            out.append({"version": version, "head": head, "rows": rows})
    return out
