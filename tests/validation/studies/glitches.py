"""Issue 4: GNSS outlier bursts (50 m) are listed as glitches; nothing fails; position holds."""

from __future__ import annotations

import numpy as np
from common import Check, Context, Section, table

NAME = "glitches"
TITLE = "Issue 4 — glitches: GNSS outlier bursts of 50 m"
SEED0 = 16000
BURSTS = (600.0, 1500.0, 2400.0, 3300.0)
SIZE_M, DUR_S = 50.0, 2.0
IMU = ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")


def plan(quick: bool) -> dict:
    n, T = (1, 900.0) if quick else (5, 3600.0)
    return {"flights": 2 * n, "flight_s": T, "cpu_s": 2 * n * T / 3600 * 3.0}


def _job(seed: int, T: float, adaptive: bool = True) -> dict:
    from navhealth.cycle import CycleOptions, analyze_flight
    from navhealth.estimation import FilterOptions
    from navhealth.estimation.consistency import true_state
    from navhealth.sensor_model import default_model
    from navhealth.simulation import simulate_flight

    bursts = [b for b in BURSTS if b + DUR_S < T]
    faults = [f"gnss_pos:spikes:{b:g}:{SIZE_M:g}:{DUR_S:g}" for b in bursts]
    log = simulate_flight(duration_s=T, seed=seed, faults=faults, with_truth=True)
    opts = CycleOptions(filter=FilterOptions(adaptive=adaptive))
    rep = analyze_flight(log, default_model(), opts)
    js = rep.to_json()
    rec, sm = rep.record, rep.smoothed
    X = true_state(sm.nav, sm.est, log.truth, rec.k)[100:]
    err3 = np.linalg.norm(X[:, 0:3], axis=1)
    errh = np.linalg.norm(X[:, 0:2], axis=1)
    gl = js["glitches"]
    per_burst = []
    for b in bursts:
        near = [g for g in gl if b - 0.05 <= g["t_s"] <= b + 1.0]
        per_burst.append({
            "t": b,
            "pos": sorted({g["channel"] for g in near if g["channel"].startswith("gnss_pos")}),
            "first_dt": min((g["t_s"] - b for g in near), default=None),
            "other": sorted({g["channel"] for g in near
                             if not g["channel"].startswith("gnss_pos")}),
        })  # fmt: skip
    in_burst = [g for g in gl if any(b - 0.05 <= g["t_s"] <= b + DUR_S + 1.0 for b in bursts)]
    return {
        "seed": seed,
        "adaptive": adaptive,
        "bursts": per_burst,
        "n_glitches": len(gl),
        "outside": len(gl) - len(in_burst),
        "states": {k: v["state"] for k, v in js["sensors"].items()},
        "max_err3": float(err3.max()),
        "max_errh": float(errh.max()),
        "max_errv": float(np.abs(X[:, 2]).max()),
        "rms_h": float(np.sqrt(np.mean(errh**2))),
    }


def run(ctx: Context) -> Section:
    p = plan(ctx.quick)
    n, T = p["flights"] // 2, p["flight_s"]
    allres = ctx.map(_job, [(SEED0 + i, T, a) for a in (True, False) for i in range(n)], "glitches")
    res, res_off = allres[:n], allres[n:]
    nb = sum(len(r["bursts"]) for r in res)
    listed = sum(bool(b["pos"]) for r in res for b in r["bursts"])
    failed = [(r["seed"], k) for r in res for k in IMU if r["states"][k] == "failed"]
    worst3 = max(r["max_err3"] for r in res)
    worsth = max(r["max_errh"] for r in res)
    checks = [
        Check("bursts listed as glitches on the gnss_pos channels within 1 s of each burst",
              listed == nb, f"{listed}/{nb} bursts"),
        Check("no sensor is failed", not failed, f"failed: {failed or 'none'}"),
        Check("smoothed position error stays within 2 m", worst3 <= 2.0,
              f"max 3-D error {worst3:.2f} m (max horizontal {worsth:.2f} m)"),
    ]  # fmt: skip
    rows = []
    for r in res + res_off:
        dts = [b["first_dt"] for b in r["bursts"] if b["first_dt"] is not None]
        n_l = sum(bool(b["pos"]) for b in r["bursts"])
        rows.append((r["seed"], "on" if r["adaptive"] else "off", f"{n_l}/{len(r['bursts'])}",
                     " ".join(str(len(b["pos"])) for b in r["bursts"]),
                     max(dts) if dts else None, r["n_glitches"], r["outside"],
                     ", ".join(k for k, v in r["states"].items() if v != "serviceable") or "none",
                     r["max_errh"], r["max_errv"], r["max_err3"], r["rms_h"]))  # fmt: skip
    body = "\n".join([
        f"{n} flights of {T:.0f} s, `mid-grade`, default adaptive-robust mode (Huber + prior "
        f"inflation). Bursts `gnss_pos:spikes:T:{SIZE_M:g}:{DUR_S:g}` at T = "
        f"{', '.join(f'{b:g}' for b in BURSTS if b + DUR_S < T)} s: every GNSS epoch in the "
        f"{DUR_S:g} s window carries a {SIZE_M:g} m outlier with a random sign per axis. "
        "Smoothed errors from the smoothed navigation solution, first 10 s excluded. The "
        "acceptance uses the default mode (prior inflation on); the same flights with "
        "`FilterOptions(adaptive=False)` (Huber only) are listed for comparison.",
        "",
        table(["seed", "prior inflation", "bursts listed", "gnss_pos channels per burst",
               "latest first glitch after burst start [s]", "glitches", "glitches outside bursts",
               "units not serviceable", "max horiz. err [m]", "max vert. err [m]",
               "max 3-D err [m]", "horiz. RMS [m]"], rows),
    ])  # fmt: skip
    return Section(NAME, TITLE, body, checks, seeds=f"{SEED0}–{SEED0 + n - 1}",
                   flight_hours=2 * n * T / 3600)  # fmt: skip
