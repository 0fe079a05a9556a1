"""Issue 3: accuracy of filter and smoother on 1 h maneuvering flights (default model)."""

from __future__ import annotations

import numpy as np
from common import Check, Context, Section, rms, table

NAME = "accuracy"
TITLE = "Issue 3 — accuracy on 1 h maneuvering flights"
SEED0 = 12000
SKIP = 100


def plan(quick: bool) -> dict:
    n, T = (1, 600.0) if quick else (3, 3600.0)
    return {"flights": n, "flight_s": T, "cpu_s": n * T / 3600 * 3.0}


def flight(seed: int, T: float) -> dict:
    from navhealth.estimation import run_forward, smooth
    from navhealth.estimation.consistency import true_state
    from navhealth.sensor_model import default_model
    from navhealth.simulation import simulate_flight

    model = default_model()
    log = simulate_flight(duration_s=T, seed=seed, with_truth=True)  # default truth model
    rec = run_forward(log, model)
    sm = smooth(rec)
    out = {}
    for tag, nav, est in (("f", rec.nav, rec.est), ("s", sm.nav, sm.est)):
        X = true_state(nav, est, log.truth, rec.k)[SKIP:]
        out[tag] = {
            "pos_h": float(np.sqrt(np.mean(X[:, 0] ** 2 + X[:, 1] ** 2))),
            "pos_v": float(rms(X[:, 2])),
            "vel": float(np.sqrt(np.mean(np.sum(X[:, 3:6] ** 2, axis=1)))),
            "vel_axes": rms(X[:, 3:6]),
            "att_arcsec": rms(X[:, 6:9]) * 206264.806,
        }
    return out


def run(ctx: Context) -> Section:
    p = plan(ctx.quick)
    n, T = p["flights"], p["flight_s"]
    res = ctx.map(flight, [(SEED0 + i, T) for i in range(n)], "accuracy")
    rows = []
    for i, r in enumerate(res):
        for tag, lab in (("f", "filter"), ("s", "smoother")):
            a = r[tag]
            rows.append((SEED0 + i, lab, a["pos_h"], a["pos_v"], a["vel"],
                         *a["vel_axes"], *a["att_arcsec"]))  # fmt: skip
    hmax = max(r["s"]["pos_h"] for r in res)
    vmax = max(r["s"]["vel"] for r in res)
    vmax_ax = max(float(np.max(r["s"]["vel_axes"])) for r in res)
    checks = [
        Check("smoothed horizontal position RMS <= 0.5 m", hmax <= 0.5, f"max {hmax:.3f} m"),
        Check("smoothed velocity RMS <= 0.02 m/s", vmax <= 0.02,
              f"max {vmax:.4f} m/s (3-D norm), worst single axis {vmax_ax:.4f} m/s"),
    ]  # fmt: skip
    body = table(
        ["seed", "solution", "horiz. pos RMS [m]", "vert. pos RMS [m]", "vel RMS 3-D [m/s]",
         "v_n", "v_e", "v_d", "roll/phi_n [arcsec]", "pitch/phi_e [arcsec]",
         "heading/phi_d [arcsec]"], rows)  # fmt: skip
    body = (
        f"{n} flights of {T:.0f} s, 100 Hz IMU / 10 Hz GNSS, default (`mid-grade`) model for "
        "truth and filter; errors of the corrected (filter) and smoothed navigation solution "
        "against the truth, in the filter's state coordinates (NED position, velocity, "
        "attitude-error angles), first 10 s excluded.\n\n" + body
    )
    return Section(NAME, TITLE, body, checks, seeds=f"{SEED0}–{SEED0 + n - 1}",
                   flight_hours=n * T / 3600)  # fmt: skip
