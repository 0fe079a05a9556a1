"""What a flight's analysis was under the model it used before (issue 15.4).

Re-analysing a flight replaces its results (:func:`navhealth.flights.results.store_results`).
When the new analysis runs under another sensor model than the one it replaces (a new model
version of the aircraft, or its first one after the prior), the statistics of the replaced one
that say what the change did are kept in the new report as ``previous_analysis``: the model it
used and, per sensor, ``beta_S_mean``, ``beta_S_max``, ``F_S_max``, the tolerance applied and
the state. A re-analysis under the same model (new tolerances, new code) keeps the block it
found, so the comparison is always with the analysis under the other model.
No schema change: the block lives in the report JSON (``flight_reports.report``).
"""

from __future__ import annotations

from typing import Any

#: the per-sensor fields kept from the replaced analysis
KEPT_FIELDS = ("beta_S_mean", "beta_S_max", "F_S_max", "state")
SCHEMA = "navhealth.previous-analysis/1"


def model_key(source: str | None, version_id: str | None) -> tuple[str | None, str | None]:
    """Which model an analysis used, as far as a comparison cares: the aircraft's version id,
    else its source (an explicit, manifest or default model)."""
    return ("aircraft", version_id) if version_id else (source, None)


def summary_of(
    report: dict[str, Any],
    *,
    model_source: str | None,
    model_version_id: str | None,
    model_version: int | None,
    analyzed_at: str | None,
    job_id: str | None,
) -> dict[str, Any]:
    """The ``previous_analysis`` block of ``report`` (the analysis about to be replaced)."""
    sensors: dict[str, dict[str, Any]] = {}
    for name, entry in (report.get("sensors") or {}).items():
        if not isinstance(entry, dict) or "F_S_max" not in entry:
            continue  # the aiding units (gnss, baro) have no beta_S
        kept = {k: entry.get(k) for k in KEPT_FIELDS}
        tol = entry.get("tolerances")
        kept["F_S_failed"] = tol.get("F_S_failed") if isinstance(tol, dict) else None
        sensors[name] = kept
    return {
        "schema": SCHEMA,
        "model_source": model_source,
        "model_version_id": model_version_id,
        "model_version": model_version,
        "analyzed_at": analyzed_at,
        "job": job_id,
        "versions": report.get("versions"),
        "sensors": sensors,
    }
