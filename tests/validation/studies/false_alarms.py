"""Issue 4: false alarms and glitch rate on healthy one-hour flights."""

from __future__ import annotations

from collections import Counter

import numpy as np
from common import Check, Context, Section, cycle_flight, table, upper95_rate

NAME = "false_alarms"
TITLE = "Issue 4 — false alarms on healthy 1 h flights"
SEED0 = 13000


def plan(quick: bool) -> dict:
    n, T = (2, 600.0) if quick else (30, 3600.0)
    return {"flights": n, "flight_s": T, "cpu_s": n * T / 3600 * 3.0}


def run(ctx: Context) -> Section:
    p = plan(ctx.quick)
    n, T = p["flights"], p["flight_s"]
    res = ctx.map(cycle_flight, [(SEED0 + i, T) for i in range(n)], "false alarms")
    hours = n * T / 3600
    units = sorted(res[0]["states"])
    failed = Counter(u for r in res for u, s in r["states"].items() if s == "failed")
    degraded = Counter(u for r in res for u, s in r["states"].items() if s == "degraded")
    any_failed = sum(any(s == "failed" for s in r["states"].values()) for r in res)
    any_deg = sum(any(s == "degraded" for s in r["states"].values()) for r in res)
    n_gl = np.array([len(r["glitches"]) for r in res])
    gl_rate = n_gl.sum() / hours
    unit_hours = hours * len(units)
    nf, nd = sum(failed.values()), sum(degraded.values())
    checks = [
        Check("no unit is `failed` in any flight", any_failed == 0,
              f"{any_failed} of {n} flights with a failed unit"),
        Check("at most 5 % of the flights have any `degraded` unit", any_deg <= 0.05 * n,
              f"{any_deg} of {n} flights ({100 * any_deg / n:.1f} %)"),
        Check("glitch list averages <= 0.1 entries per flight-hour", gl_rate <= 0.1,
              f"{gl_rate:.3f} per flight-hour ({n_gl.sum()} glitches)"),
    ]  # fmt: skip
    rows = [
        ("failed", nf, nf / unit_hours, upper95_rate(nf, unit_hours), 1e-3),
        ("degraded", nd, nd / unit_hours, upper95_rate(nd, unit_hours), 1e-2),
    ]
    fs = {u: np.array([r["F_S_max"].get(u) or np.nan for r in res], float)
          for u in units if res[0]["F_S_max"].get(u) is not None}  # fmt: skip
    tol = {u: res[0]["F_S_tol"].get(u) for u in fs}
    ch = sorted(res[0]["channels"])
    body = "\n".join([
        f"{n} healthy flights of {T:.0f} s ({hours:.0f} flight-hours), true model = filter model "
        f"= `mid-grade`. Units: {', '.join(units)} ({len(units)} units, {unit_hours:.0f} "
        "unit flight-hours).",
        "",
        table(["state", "unit-flights", "rate per unit per flight-hour",
               "95 % upper bound", "budget"], rows),
        "",
        "With 0 events in U unit-hours the 95 % upper bound is ≈ 3/U: this run can show a rate "
        "is below ~1e-2 per unit-hour but cannot by itself demonstrate 1e-3 (that needs "
        "≥ 3000 unit flight-hours); the thresholds were set for the budget by the Gumbel "
        "calibration (seeds 900000–900049).",
        "",
        "Per-sensor flight maximum of F_S (median / max over flights) against the calibrated "
        "`failed` tolerance:",
        "",
        table(["sensor", "median max F_S", "max max F_S", "F_S failed tolerance"],
              [(u, float(np.nanmedian(v)), float(np.nanmax(v)), tol[u]) for u, v in fs.items()]),
        "",
        "Forward channels (mean over flights):",
        "",
        table(["channel", "mean beta", "exceedance of gamma^2", "max F over flights",
               "flights failed"],
              [(c, float(np.mean([r["channels"][c]["beta_mean"] for r in res])),
                float(np.mean([r["channels"][c]["beta_exceed_fraction"] for r in res])),
                float(np.max([r["channels"][c]["F_max"] for r in res])),
                sum(r["channels"][c]["state"] == "failed" for r in res)) for c in ch]),
        "",
        f"Non-serviceable units seen: failed {dict(failed) or 'none'}, degraded "
        f"{dict(degraded) or 'none'}; glitches per flight: {n_gl.tolist()}.",
    ])  # fmt: skip
    return Section(NAME, TITLE, body, checks, seeds=f"{SEED0}–{SEED0 + n - 1}",
                   flight_hours=hours)  # fmt: skip
