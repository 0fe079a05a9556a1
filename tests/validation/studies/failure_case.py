"""Issue 4: the paper's failure case, accel_x step 20 sigma at 500 s, over several seeds."""

from __future__ import annotations

import numpy as np
from common import Check, Context, Section, cycle_flight, table

NAME = "failure_case"
TITLE = "Issue 4 — the paper's failure case (accel_x step 20 sigma at 500 s)"
SEED0 = 14000
ONSET = 500.0
FAULT = "accel_x:step:500:20sigma"


def plan(quick: bool) -> dict:
    n, T = (1, 900.0) if quick else (10, 3600.0)
    return {"flights": n, "flight_s": T, "cpu_s": n * T / 3600 * 3.0}


def run(ctx: Context) -> Section:
    p = plan(ctx.quick)
    n, T = p["flights"], p["flight_s"]
    res = ctx.map(_job, [(SEED0 + i, T) for i in range(n)], "failure case")
    rows, ok_fail, ok_t, ok_gyro, ok_vel = [], 0, 0, 0, 0
    for r in res:
        st, fv = r["states"], r["first"]
        f_ok = st["accel_x"] == "failed"
        t1, t0 = fv["accel_x"], r["onset"]["accel_x"]
        # the acceptance dates the first violation (causal); the onset is an estimate
        t_ok = f_ok and t1 is not None and ONSET <= t1 <= ONSET + 60
        g_ok = not any(st[g] == "failed" for g in ("gyro_x", "gyro_y", "gyro_z"))
        vf = [v for v in r["vel_F_first"].values() if v is not None]
        v1 = min(vf) if vf else None
        v_ok = v1 is not None and v1 <= ONSET + 60
        ok_fail += f_ok
        ok_t += t_ok
        ok_gyro += g_ok
        ok_vel += v_ok
        others = {k: v for k, v in st.items() if v != "serviceable" and k != "accel_x"}
        aff = sorted(k for k, v in r["affected_by"].items() if v)
        rows.append((r["seed"], st["accel_x"], t1, t0, r["F_S_max"]["accel_x"],
                     v1, ", ".join(f"{k}:{v}" for k, v in others.items()) or "none",
                     ", ".join(aff) or "none", r["ambiguous"].get("accel_x")))  # fmt: skip
    checks = [
        Check("`accel_x` is `failed`", ok_fail == n, f"{ok_fail}/{n} flights"),
        Check("first violation within 60 s after 500 s", ok_t == n, f"{ok_t}/{n} flights"),
        Check("no gyro is `failed`", ok_gyro == n, f"{ok_gyro}/{n} flights"),
        Check("the velocity channels' windowed F leaves its tolerance within 60 s after 500 s",
              ok_vel == n, f"{ok_vel}/{n} flights"),
    ]  # fmt: skip
    t1s = np.array([r[2] for r in rows if r[2] is not None], float)
    t0s = np.array([r[3] for r in rows if r[3] is not None], float)
    ordered = sum(r[2] is not None and r[3] is not None and r[3] <= r[2] for r in rows)
    body = "\n".join([
        f"{n} flights of {T:.0f} s with `{FAULT}` (`mid-grade` truth and filter model). "
        "Velocity F: the first non-overlapping N = 30 window of any `gnss_vel_*` channel above "
        "eta^2_30 = 1.775 that ends after 500 s (t = window end). *First violation*: the "
        "earliest causal alarm attributed to `accel_x` (its correction CUSUM's alarm, or the end "
        "of a forward channel's first window out of tolerance); *onset*: the estimate of when "
        "the fault began (the change point or window start behind that alarm, resolution one "
        "filter epoch), which may precede the first violation.",
        "",
        table(["seed", "accel_x state", "first violation [s]", "onset (estimate) [s]",
               "accel_x max F_S",
               "velocity F out at [s]", "other units not serviceable", "affected_by set",
               "ambiguous"], rows),
        "",
        f"Delay of the first violation after 500 s: median "
        f"{np.median(t1s) - ONSET if t1s.size else float('nan'):.1f} s, max "
        f"{t1s.max() - ONSET if t1s.size else float('nan'):.1f} s.",
        "",
        f"Onset estimate error (informational, onset − 500 s): median "
        f"{np.median(t0s) - ONSET if t0s.size else float('nan'):.1f} s, largest magnitude "
        f"{np.abs(t0s - ONSET).max() if t0s.size else float('nan'):.1f} s; onset ≤ first "
        f"violation in {ordered}/{n} flights.",
    ])  # fmt: skip
    return Section(NAME, TITLE, body, checks, seeds=f"{SEED0}–{SEED0 + n - 1}",
                   flight_hours=n * T / 3600)  # fmt: skip


def _job(seed: int, T: float) -> dict:
    return cycle_flight(seed, T, (FAULT,), vel_onset=ONSET)
