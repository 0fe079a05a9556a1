"""Issue 17 item 4: the bias prognosis on simulated ageing units whose limit crossing is known.

Each unit is one IMU axis whose true bias ages linearly with the unit's flight hours,
``b(h) = b0 + r h`` on top of the model's own Gauss-Markov bias, so it crosses the limit
``L`` (``±3 bias_sigma``, the band the aircraft page draws around the bias trend) at the
closed-form hour ``h* = (±L - b0) / r``. The unit flies ``K`` simulated flights, each
analysed by the complete cycle (:func:`navhealth.cycle.analyze_flight`, what the service runs
on one flight); the per-flight ``bias_mean`` of the report (what the service stores as the
``bias_mean`` metric) goes through the service's own prognosis,
:func:`navhealth.dashboard.sensor_outlook.sensor_outlook` (what the aircraft and fleet pages
and the trends API run): its bias part, :func:`~navhealth.dashboard.sensor_outlook.
bias_trend_prognosis` (:func:`navhealth.diagnostics.prognosis.bias_prognosis` on the current
segment's points, each at its flight's end hour, flights the decision explains by another
sensor, ``affected_by``, left out, the default window and minimum of points), against the
service's limit ``BIAS_LIMIT_SIGMA * bias_sigma``. The predicted crossing and its 95 %
interval are scored against ``h*``; the F_S part (the service's F_S prognosis) is counted
beside.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from common import Check, Context, Section, pyplot, savefig, table

from navhealth.dashboard.sensor_outlook import BIAS_LIMIT_SIGMA, bias_limit

NAME = "prognosis"
TITLE = "Issue 17 — prognosis: bias degradation model on simulated ageing units"
SEED0 = 60000  #: flight seeds SEED0 + unit * K + flight; unit draws from SEED0 - 1
SENSORS = ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")
T = 1800.0  #: flight length [s]
K = 8  #: flights per unit (the prognosis window's default length)
N_UNITS = 48
LIMIT_SIGMA = BIAS_LIMIT_SIGMA  #: the service's bias limit, in the model's bias sigma
H_CROSS = (4.5, 8.0)  #: true crossing hour drawn uniformly here (the unit flies K*T/3600 = 4 h)
B0_SIGMA = 1.0  #: starting bias drawn uniformly in [-B0, B0] sigma (along the drift)
LEVEL = 0.95
CPU_S_PER_FLIGHT_HOUR = 5.5  #: measured: sim with truth + cycle of a 30-min flight, ~2.7 s


NOTES = (
    "The design (30-min flights, 8 per unit, the true crossing 0.5–4 h after the last flight, "
    "the split of the horizontal accelerometers from the other axes) was fixed on a pilot of "
    "12 units on seeds 70000–70095, not on the seeds above; nothing was tuned on these. "
    "The prognosis scored is the service's (`sensor_outlook`, whose bias part "
    "`bias_trend_prognosis` calls `bias_prognosis`): the aircraft page, the fleet page's "
    "nearest limit and the trends API's `prognosis` run the same function on the stored "
    "`bias_mean` points."
)


def _plan_units(quick: bool) -> list[dict[str, Any]]:
    """The units' ageing, drawn once from their own generator (not from the flight seeds)."""
    from navhealth.sensor_model import default_model

    n, k, flight_s = (1, 4, 600.0) if quick else (N_UNITS, K, T)
    model = default_model()
    rng = np.random.default_rng(SEED0 - 1)
    units = []
    for u in range(N_UNITS):  # drawn for all units, so quick's unit 0 is the full run's unit 0
        sensor = SENSORS[u % len(SENSORS)]
        sign = 1.0 if rng.random() < 0.5 else -1.0
        h_star = float(rng.uniform(*H_CROSS))
        b0_rel = float(rng.uniform(-B0_SIGMA, B0_SIGMA))
        if u >= n:
            continue
        sigma = model.axis(sensor).bias_sigma
        limit = bias_limit(sigma)  # the service's limit of this model's axis
        b0 = sign * b0_rel * sigma
        rate = (sign * limit - b0) / h_star  # per flight hour
        units.append({"unit": u, "sensor": sensor, "sigma": sigma, "limit": limit, "b0": b0,
                      "rate_per_h": rate, "h_star": h_star, "flights": k, "flight_s": flight_s,
                      "seed0": SEED0 + u * K})  # fmt: skip
    return units


def plan(quick: bool) -> dict:
    units = _plan_units(quick)
    n = sum(u["flights"] for u in units)
    fs = units[0]["flight_s"]
    return {"flights": n, "flight_s": fs, "cpu_s": n * fs / 3600 * CPU_S_PER_FLIGHT_HOUR}


def _flight(unit: dict[str, Any], j: int) -> dict[str, Any]:
    """Flight ``j`` of ``unit``: simulated with the aged bias, analysed by the cycle."""
    from navhealth.cycle import analyze_flight
    from navhealth.sensor_model import default_model
    from navhealth.simulation import simulate_flight

    fs = unit["flight_s"]
    h0 = j * fs / 3600.0
    s = unit["sensor"]
    # b(h) at the flight's start, then growing at the unit's rate through the flight
    faults = [f"{s}:step:0:{unit['b0'] + unit['rate_per_h'] * h0:.9g}",
              f"{s}:ramp:0:{unit['rate_per_h'] / 3600.0:.9g}"]  # fmt: skip
    seed = unit["seed0"] + j
    log = simulate_flight(duration_s=fs, seed=seed, faults=faults, with_truth=True)
    rep = analyze_flight(log, default_model())
    js = rep.to_json()
    e = js["sensors"][s]
    kind, ax = s.split("_")
    err = log.truth.accel_err if kind == "accel" else log.truth.gyro_err
    return {
        "unit": unit["unit"],
        "j": j,
        "seed": seed,
        "hours_start": h0,
        "hours": fs / 3600.0,
        "bias_mean": e.get("bias_mean"),
        "true_mean": float(np.mean(err[:, "xyz".index(ax)])),  # the bias the flight carried
        "state": e.get("state"),
        "affected_by": e.get("affected_by"),
        "F_S_max": e.get("F_S_max"),
        "F_S_tol": e.get("tolerances") or {},
        "insufficient": bool(js.get("insufficient_data")),
    }


def _clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    from scipy.stats import beta

    if n == 0:
        return (math.nan, math.nan)
    a = (1.0 - level) / 2.0
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1.0 - a, k + 1, n - k))
    return lo, hi


def _points(flights: list[dict[str, Any]]) -> tuple[list, list, dict[str, float]]:
    """The flights as the service's trend points (F_S, bias) and their durations."""
    from navhealth.dashboard.point_states import Relation

    def pts(key: str) -> list[dict[str, Any]]:
        return [{"flight": str(f["j"]), "flight_hours": f["hours_start"], "value": f[key],
                 "relation": Relation("affected_by", f["affected_by"]) if f["affected_by"]
                 else None} for f in flights]  # fmt: skip

    return pts("F_S_max"), pts("bias_mean"), {str(f["j"]): f["hours"] for f in flights}


def _score(unit: dict[str, Any], flights: list[dict[str, Any]]) -> dict[str, Any]:
    """The unit's bias prognosis from its flights, against the known crossing."""
    from navhealth.dashboard.sensor_outlook import sensor_outlook

    flights = sorted(flights, key=lambda f: f["j"])
    used = [f for f in flights if not f["affected_by"]]  # the service's rule, for the diagnostics
    hours = [f["hours_start"] + f["hours"] for f in used]  # a point at the flight's end
    fs_pts, bias_pts, dur = _points(flights)
    tol = flights[-1]["F_S_tol"]
    lim = sorted(((n, tol[m]) for n, m in (("degraded", "F_S_degraded"), ("failed", "F_S_failed"))
                  if tol.get(m) is not None), key=lambda kv: kv[1])  # fmt: skip
    # the service's prognosis of the sensor: its bias part is scored, its F_S part counted
    outlook = sensor_outlook(fs_pts, bias_pts, breaks=[], limits=lim, bias_sigma=unit["sigma"],
                             duration_h=dur)  # fmt: skip
    if outlook.bias_limit != unit["limit"]:  # the units were planned on the service's limit
        raise RuntimeError(f"bias limit {outlook.bias_limit} != the unit's {unit['limit']}")
    p, fs_prog = outlook.bias.prognosis, outlook.fs.prognosis
    last = hours[-1] if hours else 0.0
    true_left = unit["h_star"] - last
    # the per-flight estimate against the bias the flight carried, and the line's own scatter
    est = np.array([f["bias_mean"] for f in used], float) / unit["sigma"]
    tru = np.array([f["true_mean"] for f in used], float) / unit["sigma"]
    mid = np.array([f["hours_start"] + f["hours"] / 2 for f in used])
    line = (unit["b0"] + unit["rate_per_h"] * mid) / unit["sigma"]
    hh = np.array(hours)
    resid_sd = math.nan
    if est.size >= 3:
        c = np.polyfit(hh, est, 1)
        resid_sd = float(np.sqrt(np.sum((est - np.polyval(c, hh)) ** 2) / (est.size - 2)))
    gain = math.nan
    if est.size >= 3 and np.ptp(tru) > 0:
        gain = float(np.polyfit(tru, est, 1)[0])  # 1: the estimate follows the true bias
    out = {
        "unit": unit["unit"], "sensor": unit["sensor"], "status": p.status, "n": p.n,
        "h_star": unit["h_star"], "last": last, "true_left": true_left,
        "hours": p.hours, "lo": p.hours_lo, "hi": p.hours_hi,
        "covered": p.status == "to_limit" and p.hours_lo <= true_left <= p.hours_hi,
        "err": (p.hours - true_left) if p.status == "to_limit" else None,
        "fs_status": fs_prog.status, "fs_limit": fs_prog.limit_name,
        "states": [f["state"] for f in flights],
        "insufficient_flights": sum(f["insufficient"] for f in flights),
        "left_out": len(flights) - len(used),
        "est_err_sd": float(np.std(est - tru, ddof=1)) if est.size > 1 else math.nan,
        "gm_sd": float(np.std(tru - line, ddof=1)) if est.size > 1 else math.nan,
        "resid_sd": resid_sd, "gain": gain,
        "line_rms": float(np.sqrt(np.mean((est - line) ** 2))) if est.size else math.nan,
        "est_err_mean": float(np.mean(est - tru)) if est.size else math.nan,
    }  # fmt: skip
    return out


def _group(scores: list[dict[str, Any]], label: str) -> tuple:
    tl = [s for s in scores if s["status"] == "to_limit"]
    cov = sum(s["covered"] for s in tl)
    lo, hi = _clopper_pearson(cov, len(tl))
    errs = [abs(s["err"]) for s in tl]

    def med(key: str) -> float:
        v = [s[key] for s in scores if math.isfinite(s[key])]
        return float(np.median(v)) if v else math.nan

    return (label, len(scores), len(tl), sum(s["status"] == "no_trend" for s in scores),
            sum(s["status"] == "beyond" for s in scores),
            sum(s["status"] == "too_few" for s in scores),
            f"{cov}/{len(tl)}" if tl else "–",
            f"{100 * cov / len(tl):.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]" if tl else "–",
            float(np.median(errs)) if errs else None,
            float(np.median([s["err"] for s in tl])) if tl else None,
            float(np.median([s["true_left"] for s in tl])) if tl else None,
            med("gain"), med("est_err_sd"), med("gm_sd"), med("resid_sd"),
            med("line_rms"))  # fmt: skip


def run(ctx: Context) -> Section:
    units = _plan_units(ctx.quick)
    args = [(u, j) for u in units for j in range(u["flights"])]
    res = ctx.map(_flight, args, "prognosis")
    scores = [_score(u, [r for r in res if r["unit"] == u["unit"]]) for u in units]
    tl = [s for s in scores if s["status"] == "to_limit"]
    n_cov = sum(s["covered"] for s in tl)
    cov = n_cov / len(tl) if tl else math.nan
    lo, hi = _clopper_pearson(n_cov, len(tl))
    errs = np.array([s["err"] for s in tl], float)
    med_abs = float(np.median(np.abs(errs))) if tl else math.nan
    too_few = sum(s["status"] == "too_few" for s in scores)
    no_trend = sum(s["status"] == "no_trend" for s in scores)
    beyond = sum(s["status"] == "beyond" for s in scores)
    insuff_fl = sum(s["insufficient_flights"] for s in scores)
    consistent = bool(tl) and lo <= LEVEL <= hi
    checks = [
        Check("validated on ≥ 20 simulated ageing units whose limit crossing is known",
              len(scores) >= 20, f"{len(scores)} units, {len(tl)} with a bounded interval"),
        Check("coverage of the 95 % prediction interval reported beside 95 % (pass: 95 % inside "
              "the coverage's two-sided 95 % Clopper-Pearson interval)", consistent,
              f"{n_cov}/{len(tl)} = {100 * cov:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] "
              "beside 95 %" if tl else "no unit gave a bounded interval"),
        Check("median error of the predicted hours (reported; the issue sets no bound)",
              bool(tl), f"median |predicted − true| = {med_abs:.2f} h (median signed "
              f"{float(np.median(errs)):+.2f} h) over {len(tl)} units; true hours left: "
              f"median {float(np.median([s['true_left'] for s in tl])):.2f} h" if tl
              else "no unit gave a bounded interval"),
        Check("an \"insufficient data\" answer where there is not enough (reported)", True,
              f"{too_few} units too_few (insufficient data), {no_trend} no_trend, {beyond} "
              f"beyond; {insuff_fl} of {len(args)} flights with insufficient_data"),
    ]  # fmt: skip
    fl_h = units[0]["flight_s"] / 3600
    k = units[0]["flights"]
    rows = [_group(scores, "all")]
    # split fixed before this run (on the pilot's seeds, see the notes): the horizontal
    # accelerometer biases are only weakly observable (coupled with tilt), the others are not
    for label, names in (
        ("accel_z + gyros", ("accel_z", "gyro_x", "gyro_y", "gyro_z")),
        ("accel_x + accel_y", ("accel_x", "accel_y")),
    ):
        grp = [s for s in scores if s["sensor"] in names]
        if grp and len(grp) < len(scores):
            rows.append(_group(grp, label))
    rows += [_group([s for s in scores if s["sensor"] == name], name) for name in SENSORS
             if any(s["sensor"] == name for s in scores)]  # fmt: skip
    body = [
        f"{len(scores)} units (IMU axes taken in turn: accel x, y, z, gyro x, y, z), each "
        f"flying {k} flights of {fl_h * 60:.0f} min (maneuvering profile, `mid-grade` truth and "
        "filter model, one seed per flight). A unit's true bias is the model's Gauss-Markov "
        "bias plus `b(h) = b0 + r h` over its flight hours `h` (a `step` of `b` at the "
        "flight's start plus a `ramp` at `r`, so the bias is continuous across flights), with "
        f"`b0` uniform in ±{B0_SIGMA:g} sigma and `r` set so that `b` reaches the limit "
        f"±{LIMIT_SIGMA:g} bias_sigma (the page's band) at a true hour `h*` drawn uniformly in "
        f"[{H_CROSS[0]:g}, {H_CROSS[1]:g}] h, sign random. Each flight goes through "
        "`analyze_flight`; its report's `bias_mean` is the point, placed at the flight's end "
        "hour (as the service places its trend points), flights the decision explains by "
        "another sensor left out; the service's bias prognosis (`sensor_outlook`'s "
        "`bias_trend_prognosis`: `bias_prognosis`, default window 8, at least 4 points, "
        "level 0.95) predicts the hours to the limit from the last point. *Covered*: the "
        "interval contains `h* − last hour`; the coverage is over the units with a bounded "
        "interval (`to_limit`), with its two-sided 95 % Clopper-Pearson interval; *error*: "
        "predicted − true hours left. Diagnostics, in bias sigma: *gain* = slope of the "
        "per-flight estimate on the flight's true mean bias (1: unbiased), *estimate error "
        "sd* = sd of estimate − true mean, *bias scatter sd* = sd of the true flight mean "
        "about the ageing line (the Gauss-Markov part), *residual sd* = scatter of the points "
        "about the fitted line (what the interval is built from), *scatter about the true "
        "line* = RMS of estimate − ageing line at mid-flight; medians over units.",
        "",
        table(
            [
                "units",
                "n",
                "to_limit",
                "no_trend",
                "beyond",
                "too_few",
                "covered",
                "coverage [95 % CI]",
                "median abs error [h]",
                "median signed error [h]",
                "median true hours left",
                "median gain",
                "median estimate error sd",
                "median bias scatter sd",
                "median residual sd",
                "median scatter about the true line",
            ],
            rows,
        ),  # fmt: skip
    ]
    fs_counts: dict[str, int] = {}
    for s in scores:
        key = s["fs_status"] + (f" ({s['fs_limit']})" if s["fs_status"] == "to_limit" else "")
        fs_counts[key] = fs_counts.get(key, 0) + 1
    flagged = sum(st != "serviceable" for s in scores for st in s["states"])
    body += [
        "",
        "The service's F_S prognosis (`sensor_prognosis`, the fleet and aircraft pages' "
        "function) on the same units' flights of the aged axis: "
        + ", ".join(f"{v} {k}" for k, v in sorted(fs_counts.items()))
        + f"; the aged axis was judged other than serviceable on {flagged} of {len(args)} "
        f"flights, and {sum(s['left_out'] for s in scores)} flights were left out as "
        "`affected_by` another sensor.",
    ]
    # the prose is drawn from the numbers: what the coverage says and, when it misses, why
    if tl:
        verdict = ("is consistent with" if consistent else
                   "is above" if lo > LEVEL else "falls short of")  # fmt: skip
        diag = rows[0]
        gain, est_sd, gm_sd, res_sd = diag[11], diag[12], diag[13], diag[14]
        prose = [f"The measured coverage {100 * cov:.1f} % {verdict} the nominal 95 % "
                 f"(Clopper-Pearson [{100 * lo:.1f}, {100 * hi:.1f}] % over {len(tl)} "
                 "intervals)."]  # fmt: skip
        prose.append(
            f"The per-flight estimate follows the true flight bias with median gain "
            f"{gain:.2f} and an error sd of {est_sd:.2f} sigma, beside a flight-to-flight "
            f"bias scatter of {gm_sd:.2f} sigma; the fit's residual sd is {res_sd:.2f} sigma."
        )
        line_rms = diag[15]
        ratio = res_sd / line_rms
        scale = "close to" if abs(ratio - 1) < 0.2 else "below" if ratio < 1 else "above"
        prose.append(
            f"About the true ageing line the points scatter by {line_rms:.2f} sigma (median "
            f"RMS), so the interval's scale (the residual sd) is {scale} the points' actual "
            "scatter."
        )
        for r in rows[1:]:
            if not r[2] or r[6] == "–":
                continue
            k_cov, n_tl = (int(v) for v in r[6].split("/"))
            c_lo, c_hi = _clopper_pearson(k_cov, n_tl)
            if c_lo <= LEVEL <= c_hi:
                continue
            why = f"median gain {r[11]:.2f}, median signed error {r[9]:+.2f} h"
            if r[11] < 0.85 and r[9] > 0:
                why += (
                    "; the estimate is drawn towards the prior's zero mean (a weakly "
                    "observable state), so the fitted line is too flat and the crossing "
                    "predicted late, whatever the interval's width"
                )
            elif r[11] > 1.15 and r[9] < 0:
                why += "; the estimate overshoots the true bias, so the crossing comes early"
            prose.append(f"On {r[0]} the coverage {k_cov}/{n_tl} is outside what 95 % allows "
                         f"({why}).")  # fmt: skip
        late = float(np.median(errs))
        prose.append(
            f"Points stand at each flight's end while a flight's mean bias is that of its "
            f"middle, which by itself predicts {fl_h / 2:.2f} h late; the median signed error "
            f"is {late:+.2f} h."
        )
        body += ["", " ".join(prose)]
    if not ctx.quick:
        urows = [(s["unit"], s["sensor"], s["h_star"], s["status"], s["true_left"],
                  s["hours"], s["lo"], s["hi"], "yes" if s["covered"] else "no")
                 for s in scores]  # fmt: skip
        body += ["", "<details><summary>Per unit</summary>", "",
                 table(["unit", "sensor", "true h*", "status", "true hours left",
                        "predicted", "lower", "upper", "covered"], urows),
                 "", "</details>"]  # fmt: skip
    plt = pyplot()
    if plt is not None and not ctx.quick and tl:
        fig, ax = plt.subplots(figsize=(5.5, 4))
        for s in tl:
            c = "tab:blue" if s["sensor"].startswith("accel") else "tab:orange"
            ax.errorbar(s["true_left"], s["hours"], yerr=[[s["hours"] - s["lo"]],
                        [min(s["hi"], 50.0) - s["hours"]]], fmt="o", color=c,
                        mfc="none" if not s["covered"] else c, ms=4, lw=0.8)  # fmt: skip
        m = max(s["true_left"] for s in tl) * 1.1
        ax.plot([0, m], [0, m], "k--", lw=0.8)
        ax.set(
            xlabel="true hours to the limit",
            ylabel="predicted (95 % interval)",
            ylim=(0, max(3 * m, 1)),
            title="bias prognosis: accel blue, gyro orange",
        )
        fig.tight_layout()
        body += ["", savefig(fig, ctx, "prognosis_units")]
    return Section(NAME, TITLE, "\n".join(body), checks,
                   seeds=f"{SEED0}–{SEED0 + (units[-1]['unit'] + 1) * K - 1} (flights) and "
                   f"{SEED0 - 1} (the units' ageing draws)",
                   flight_hours=len(args) * units[0]["flight_s"] / 3600,
                   notes=NOTES)  # fmt: skip
