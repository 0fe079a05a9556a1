"""Issue 14 item 4: healthy flights at 1, 5, 10 and 20 Hz GNSS, each judged with tolerances
calibrated for its profile (the packaged 10 Hz one, the others made here and cached)."""

from __future__ import annotations

from pathlib import Path

from common import Check, Context, Section, cycle_flight, table

NAME = "false_alarms_by_rate"
TITLE = "Issue 14 — false alarms per GNSS rate, tolerances calibrated for each profile"
RATES = (1.0, 5.0, 10.0, 20.0)
#: calibration flights per rate other than 10 Hz (10 Hz: the packaged calibration, seeds
#: 900000-900049); seeds 930000 + 1000 * rate + i, disjoint from every other seed set
CAL_FLIGHTS = 50
CAL_SEED0 = 930_000
#: healthy judged flights per rate; seeds 40000 + 1000 * rate + i, disjoint from calibration
#: and from every other study's seeds (all below 20000)
SEED0 = 40_000
CACHE = Path(__file__).resolve().parents[3] / "var" / "validation-calibrations"


def plan(quick: bool) -> dict:
    n_cal, n, T = (10, 2, 600.0) if quick else (CAL_FLIGHTS, 20, 3600.0)
    cal_rates = [r for r in RATES if r != 10.0]
    # 20 Hz GNSS costs about twice the epochs of 10 Hz
    hours = (n_cal * len(cal_rates) + n * len(RATES)) * T / 3600
    return {"flights": n_cal * len(cal_rates) + n * len(RATES), "flight_s": T,
            "n_cal": n_cal, "n": n, "cpu_s": hours * 3.5}  # fmt: skip


def _calibration_maxima(seed: int, T: float, gnss_hz: float) -> dict:
    from navhealth.diagnostics.calibration import flight_maxima
    from navhealth.sensor_model import default_model

    return flight_maxima(default_model(), [seed], duration_s=T, gnss_hz=gnss_hz)


def _poisson_p(k: int, mu: float) -> float:
    """P(X >= k) for X ~ Poisson(mu): the one-sided p-value of k events."""
    from scipy.stats import poisson

    return float(poisson.sf(k - 1, mu)) if k > 0 else 1.0


def run(ctx: Context) -> Section:
    from navhealth.diagnostics.calibration import BUDGET_DEGRADED, BUDGET_FAILED, calibration_block
    from navhealth.diagnostics.calibration_cache import CalibrationCache
    from navhealth.diagnostics.profile import CALIBRATION_CLASS, FlightProfile, model_fingerprint
    from navhealth.sensor_model import SENSORS, default_model

    p = plan(ctx.quick)
    T, n_cal, n = p["flight_s"], p["n_cal"], p["n"]
    model = default_model()
    fp = model_fingerprint(model)
    cache_dir = CACHE / ("quick" if ctx.quick else "full")
    cache = CalibrationCache(cache_dir)
    cal_notes = []
    cal_hours = 0.0  # calibration flight-hours simulated in this run (not taken from the cache)
    for rate in RATES:
        if rate == 10.0:
            continue
        prof = FlightProfile(100.0, rate, CALIBRATION_CLASS)
        seeds = [CAL_SEED0 + int(1000 * rate) + i for i in range(n_cal)]
        have = cache.get(fp, prof)
        reused = have is not None and have["calibration"]["seeds"] == [seeds[0], seeds[-1]]
        if not reused:
            cal_hours += n_cal * T / 3600
            label = f"calibrate {rate:g} Hz"
            per = ctx.map(_calibration_maxima, [(s, T, rate) for s in seeds], label)
            maxima = {s: [m[s][0] for m in per] for s in SENSORS}
            cache.put(fp, prof, calibration_block(model, maxima, profile=prof, flight_s=T,
                                                  seeds=seeds))  # fmt: skip
        cal_notes.append(
            f"{rate:g} Hz: seeds {seeds[0]}–{seeds[-1]}"
            + (", from the cache of an earlier run with these seeds" if reused else "")
        )
    rows, checks, hours_all = [], [], 0.0
    for rate in RATES:
        seeds = [SEED0 + int(1000 * rate) + i for i in range(n)]
        res = ctx.map(cycle_flight, [(s, T) for s in seeds], f"healthy {rate:g} Hz",
                      kwargs={"gnss_hz": rate, "calibration_dir": str(cache_dir)})  # fmt: skip
        hours = n * T / 3600
        hours_all += hours
        units = sorted(res[0]["states"])
        unit_hours = hours * len(units)
        nf = sum(s == "failed" for r in res for s in r["states"].values())
        nd = sum(s == "degraded" for r in res for s in r["states"].values())
        warned = sum(bool(r["warnings"]) for r in res)
        pf = _poisson_p(nf, BUDGET_FAILED * unit_hours)
        pd = _poisson_p(nd, BUDGET_DEGRADED * unit_hours)
        source = res[0]["tolerance_source"] or ""
        rows.append((f"{rate:g} Hz", f"{hours:.0f}", len(units), nf, f"{pf:.3g}", nd,
                     f"{pd:.3g}", warned, source.split(" /")[0]))  # fmt: skip
        checks.append(Check(
            f"{rate:g} Hz GNSS, ≥ 20 flight-hours: failed and degraded unit counts consistent "
            "with the budgets (one-sided Poisson test at 1 %), every flight judged with "
            "tolerances calibrated for its profile",
            pf >= 0.01 and pd >= 0.01 and warned == 0 and (ctx.quick or hours >= 20),
            f"failed {nf} (p = {pf:.3g}), degraded {nd} (p = {pd:.3g}) in {unit_hours:.0f} "
            f"unit flight-hours; {warned} flights with a tolerance warning"))  # fmt: skip
    body = "\n".join([
        f"Healthy flights of {T:.0f} s, `mid-grade` true and filter model, 100 Hz IMU, per "
        f"GNSS rate. Tolerances: 10 Hz the packaged calibration (seeds 900000–900049); the "
        f"others calibrated here by `navhealth.diagnostics.calibration` on {n_cal} flights each "
        f"({'; '.join(cal_notes)}), kept in a calibration cache that the analyses search by "
        "model fingerprint and the flight's measured rates. The judged flights' seeds "
        f"({SEED0} + 1000 × rate + i) sized nothing and no other study uses them. Budgets per "
        "unit and flight-hour: failed "
        f"{BUDGET_FAILED:g}, degraded {BUDGET_DEGRADED:g}; p is P(X ≥ count) for X Poisson "
        "with mean budget × unit flight-hours.",
        "",
        table(["GNSS", "flight-hours", "units", "failed", "p failed", "degraded",
               "p degraded", "flights warned", "tolerances used"], rows),
        "",
        f"Poisson p-values near 1 with 0 events mean only that the counts are not above the "
        f"budget: {hours_all:.0f} flight-hours cannot show a rate of 1e-3 per unit-hour is met "
        "with margin.",
    ])  # fmt: skip
    judged = ", ".join(f"{SEED0 + int(1000 * r)}–{SEED0 + int(1000 * r) + n - 1}" for r in RATES)
    return Section(NAME, TITLE, body, checks, seeds=f"{judged} (calibration seeds above)",
                   flight_hours=hours_all + cal_hours)  # fmt: skip
