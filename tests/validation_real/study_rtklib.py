"""Study 1: the rtklibexplorer drive and walk (real MEMS IMU, u-blox RTK as the reference).

* GNSS degraded to single-point quality (1 Hz, seeded white noise 2/2/3.5 m, 0.1/0.1/0.15
  m/s, those sigmas declared) with 10/30/60 s outages; filter and smoother position errors
  against the RTK-fixed solution during the outages.
* Tuning of the consumer-MEMS IMU parameters on the drive's outage runs only; the same
  candidates are then judged on the walk (which took no part in the choice).
* The RTK GNSS floor: tuned on the drive's healthy RTK run (beta means near 1), judged on the walk.
* beta/F statistics of the healthy runs.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from vr_common import (
    Reference,
    Section,
    degrade_gnss,
    errors_vs_ref,
    fmt,
    pyplot,
    rtk_reference,
    rtklib_zip,
    save_fig,
    sigma_at,
    table,
)

from navhealth.cycle import CycleOptions, analyze_flight
from navhealth.estimation import FilterOptions, run_forward, smooth
from navhealth.flightlog import read_any
from navhealth.flightlog.log import FlightLog
from navhealth.sensor_model import SensorModel, load_model

NAME = "rtklib"
#: outage placements [start, end) in log seconds (the drive is stationary until ~39 s)
DRIVE_SETS = [
    [(80.0, 90.0), (150.0, 180.0), (260.0, 320.0)],
    [(360.0, 370.0), (400.0, 430.0), (470.0, 530.0)],
    [(110.0, 170.0), (230.0, 260.0), (330.0, 340.0)],
]
WALK_SETS = [
    [(20.0, 30.0), (45.0, 75.0)],
    [(85.0, 95.0), (100.0, 130.0)],
    [(30.0, 90.0)],
]
SP_SIGMA_POS = (2.0, 2.0, 3.5)
SP_SIGMA_VEL = (0.1, 0.1, 0.15)
TUNE_SEED = 11
JUDGE_SEEDS = (21, 22)
POS_CH = ("gnss_pos_n", "gnss_pos_e", "gnss_pos_d")
VEL_CH = ("gnss_vel_n", "gnss_vel_e", "gnss_vel_d")


def plan(quick: bool) -> dict:
    return {"cpu_s": 40.0 if quick else 200.0}


@dataclass
class Flight:
    which: str
    log: FlightLog
    ref: Reference
    lever: tuple[float, float, float]
    note: str


def load(which: str, tmp: Path) -> Flight:
    """Read a set through ``read_any``; for the walk also say what the reader did for heading."""
    from navhealth.flightlog.readers import _common

    log = read_any(rtklib_zip(tmp, which))
    note = log.manifest.extra.get("initial_attitude_source", "")
    if which == "walk" and not log.manifest.initial.has_attitude:
        # the walk never reaches the reader's 3 m/s course threshold, so the reader leaves
        # the attitude to the filter's coarse alignment (gyrocompassing with MEMS gyros ->
        # an arbitrary heading). Re-read with the threshold lowered to 1 m/s (RTK velocity
        # noise ~1 cm/s, so the course is good to ~1 deg at 1 m/s).
        from navhealth.estimation.forward import initial_attitude
        from navhealth.kinematics.rotations import quat_to_euler

        gc = math.degrees(quat_to_euler(initial_attitude(log)[None, :])[0, 2]) % 360
        old = _common.COURSE_MIN_SPEED
        _common.COURSE_MIN_SPEED = 1.0
        try:
            log = read_any(rtklib_zip(tmp, which))
        finally:
            _common.COURSE_MIN_SPEED = old
        note = (
            f"reader: {note}; its gyrocompassing heading would be {gc:.0f} deg. Used here: "
            "re-read with the course threshold at 1 m/s -> "
            f"{log.manifest.extra['initial_attitude_source']}"
            f"; heading {log.manifest.initial.heading_deg:.1f} deg"
        )
    ref = rtk_reference(log, which)
    return Flight(which, log, ref, tuple(log.manifest.lever_arm_m), note)


def with_imu(base: SensorModel, name: str, acc_nd, gyr_nd, acc_b, gyr_b, tau) -> SensorModel:
    d = base.to_dict()
    d["name"] = name
    for kind, nd, b in (("accel", acc_nd, acc_b), ("gyro", gyr_nd, gyr_b)):
        for ax in "xyz":
            d[kind][ax].update(noise_density=nd, bias_sigma=b, tau_s=tau)
    return SensorModel.model_validate(d)


def with_gnss(base: SensorModel, pos: float, vel: float) -> SensorModel:
    d = base.to_dict()
    d["gnss"] = {"pos_sigma_m": [pos, pos, pos], "vel_sigma_mps": [vel, vel, vel]}
    return SensorModel.model_validate(d)


def outage_errors(fl: Flight, log: FlightLog, model: SensorModel, outages) -> list[dict]:
    """Filter and smoother errors vs the RTK-fixed reference inside each outage."""
    rec = run_forward(log, model, FilterOptions())
    sm = smooth(rec)
    out = []
    g = log.gnss
    for a, b in outages:
        sel = fl.ref.fixed & (fl.ref.t >= a) & (fl.ref.t < b)
        if sel.sum() < 4:
            continue
        ef = errors_vs_ref(rec.t, rec.nav, fl.lever, fl.ref, sel)
        es = errors_vs_ref(sm.t, sm.nav, fl.lever, fl.ref, sel)
        hf, hs = np.hypot(ef[:, 0], ef[:, 1]), np.hypot(es[:, 0], es[:, 1])
        sf = sigma_at(rec.t, rec.P_diag, fl.ref.t[sel])
        # baseline without the INS: last fix before the outage moved on at its velocity
        j = int(np.searchsorted(g.t, a) - 1)
        dtq = fl.ref.t[sel] - g.t[j]
        from navhealth.kinematics.earth import ned_offset_m

        d0 = ned_offset_m(
            np.radians(g.lat_deg[j]),
            np.radians(g.lon_deg[j]),
            g.alt_m[j],
            fl.ref.lat[sel],
            fl.ref.lon[sel],
            fl.ref.h[sel],
        )
        dr = d0[:, :2] + dtq[:, None] * g.v_n[j, :2]
        out.append(
            dict(
                start=a,
                dur=b - a,
                f_max=float(hf.max()),
                f_rms=float(np.sqrt(np.mean(hf**2))),
                f_end=float(hf[-1]),
                s_max=float(hs.max()),
                s_rms=float(np.sqrt(np.mean(hs**2))),
                v_max=float(np.abs(ef[:, 2]).max()),
                nees=float(np.sqrt(np.mean((hf / sf) ** 2))),
                dr_max=float(np.hypot(dr[:, 0], dr[:, 1]).max()),
                t=fl.ref.t[sel],
                hf=hf,
                hs=hs,
                sf=sf,
            )
        )
    return out


def run_sets(fl, model, sets, seeds):
    res = []
    for seed in seeds:
        for k, outages in enumerate(sets):
            log = degrade_gnss(
                fl.log,
                fl.ref,
                seed=seed + 100 * k,
                outages=outages,
                sigma_pos=SP_SIGMA_POS,
                sigma_vel=SP_SIGMA_VEL,
            )
            res += outage_errors(fl, log, model, outages)
    return res


def score(res) -> tuple[float, float]:
    """(geometric mean of the filter's horizontal RMS error, RMS of normalised error)."""
    j = float(np.exp(np.mean(np.log([r["f_rms"] + r["s_rms"] for r in res]))))
    c = float(np.sqrt(np.mean([r["nees"] ** 2 for r in res])))
    return j, c


def candidates(base: SensorModel, quick: bool):
    """The tuning grid: noise densities, residual bias sigmas, tau."""
    acc_nd = (5e-4, 1e-3, 2e-3) if not quick else (1e-3,)
    gyr_nd = (5e-5, 1e-4, 1.75e-4) if not quick else (1e-4, 1.75e-4)
    acc_b = (0.03, 0.1)
    gyr_b = (1e-3, 5e-3)
    taus = (100.0, 300.0) if not quick else (100.0,)
    for an in acc_nd:
        for gn in gyr_nd:
            for ab in acc_b:
                for gb in gyr_b:
                    for tau in taus:
                        yield with_imu(base, "cand", an, gn, ab, gb, tau), (an, gn, ab, gb, tau)


def beta_stats(rep) -> dict:
    ch = rep.channels
    return {c: (ch[c]["beta_mean"], ch[c]["F_max"], ch[c]["state"]) for c in POS_CH + VEL_CH}


def run(ctx) -> Section:
    t0 = time.time()
    quick = ctx.quick
    tmp = Path(tempfile.mkdtemp(prefix="nh-vr-"))
    drive, walk = load("drive", tmp), load("walk", tmp)
    base = load_model("mems-consumer")
    numbers: dict = {}
    checks: list[tuple[str, bool]] = []
    md: list[str] = ["## 1. rtklibexplorer drive and walk (real MEMS IMU, RTK reference)\n"]
    md.append(
        f"Drive: {drive.log.duration_s:.0f} s, {len(drive.log.imu.t)} IMU samples, "
        f"{len(drive.log.gnss.t)} RTK fixes (Q = 1: {int(drive.ref.fixed.sum())}); walk: "
        f"{walk.log.duration_s:.0f} s, {len(walk.log.imu.t)} IMU samples, "
        f"{len(walk.log.gnss.t)} fixes (Q = 1: {int(walk.ref.fixed.sum())}, the rest float). "
        "Errors are antenna positions (INS + C_nb·lever arm, interpolated linearly between "
        "the 10 Hz filter epochs) minus the RTK-**fixed** solution at its epochs (float "
        "epochs are not used as reference).\n"
    )
    md.append(f"- Drive initial attitude: {drive.note}.")
    md.append(f"- Walk initial attitude: {walk.note}.\n")

    # ---- tuning on the drive ------------------------------------------------------------
    grid = []
    for cand, par in candidates(base, quick):
        res = run_sets(drive, cand, DRIVE_SETS, (TUNE_SEED,))
        j, c = score(res)
        grid.append((j, c, par))
    base_par = (2e-3, 1.75e-4, 0.1, 5e-3, 100.0)
    ok = [g for g in grid if 0.7 <= g[1] <= 1.5] or grid
    j_best = min(g[0] for g in ok)
    # near-ties (objective within 0.5 %): the one closest to the datasheet preset (log distance)
    ties = [g for g in ok if g[0] <= 1.005 * j_best]
    best = min(
        ties, key=lambda g: sum(abs(math.log(a / b)) for a, b in zip(g[2], base_par, strict=True))
    )
    an, gn, ab, gb, tau = best[2]
    tuned = with_imu(base, "mems-consumer-tuned", an, gn, ab, gb, tau)
    pre = load_model("mems-consumer-tuned")
    checks.append(
        (
            "preset mems-consumer-tuned in sensor_model.py equals the drive's tuning result",
            all(
                math.isclose(getattr(pre.axis(f"{k}_{a}"), f), getattr(tuned.axis(f"{k}_{a}"), f))
                for k in ("accel", "gyro")
                for a in "xyz"
                for f in ("noise_density", "bias_sigma", "tau_s")
            ),
        )
    )
    numbers["tuned"] = dict(accel_nd=an, gyro_nd=gn, accel_bias=ab, gyro_bias=gb, tau=tau)
    base_score = next((g for g in grid if g[2] == base_par), None)
    md.append("### Tuning the consumer-MEMS IMU parameters (drive only)\n")
    md.append(
        f"Grid: {len(grid)} candidates (accelerometer noise density × gyro noise density × "
        "accelerometer residual bias σ × gyro bias σ × τ, same value on all axes). Each "
        f"candidate runs the drive's {len(DRIVE_SETS)} outage placements "
        f"({', '.join('/'.join(f'{b - a:.0f}' for a, b in s) for s in DRIVE_SETS)} s) with "
        f"noise seed {TUNE_SEED}. Objective: geometric mean over the 9 outages of "
        "(filter + smoother horizontal RMS error), among candidates whose filter is "
        "consistent during the outages (RMS of horizontal error / filter σ_h between 0.7 "
        "and 1.5). The walk played no part in this choice; judging uses other noise seeds "
        f"({', '.join(map(str, JUDGE_SEEDS))}) on the drive and the walk.\n"
    )
    rows = []
    show = sorted(ok, key=lambda g: g[0])[:6]
    free = min(grid, key=lambda g: g[0])
    for tag, g in (
        [("", x) for x in show]
        + [("best unconstrained: ", free)]
        + ([("mems-consumer: ", base_score)] if base_score else [])
    ):
        j, c, par = g
        mark = " ← chosen" if g is best else ""
        rows.append(
            [tag + fmt(par[0], 5)]
            + [fmt(x, 5) for x in par[1:4]]
            + [f"{par[4]:.0f}", fmt(j), fmt(c) + mark]
        )
    md.append(
        table(
            [
                "accel nd [m/s²/√Hz]",
                "gyro nd [rad/s/√Hz]",
                "accel bias σ [m/s²]",
                "gyro bias σ [rad/s]",
                "τ [s]",
                "objective [m]",
                "consistency",
            ],
            rows,
        )
    )
    md.append(
        f"\nThe 6 best consistent candidates, the best without the consistency condition and "
        "the untuned preset. Near-ties (objective within 0.5 % of the best) are broken by "
        "the smallest change from the datasheet preset. Chosen: "
        f"`mems-consumer-tuned` = accel nd {an:g}, gyro nd {gn:g}, accel bias σ {ab:g}, "
        f"gyro bias σ {gb:g}, τ {tau:g} s.\n"
    )

    # ---- judging: drive (new seeds) and walk ----------------------------------------------
    md.append("### Outage errors (single-point GNSS, filter and smoother vs RTK fixed)\n")
    rows = []
    all_res = {}
    for fl, sets in ((drive, DRIVE_SETS), (walk, WALK_SETS)):
        for mname, model in (("mems-consumer", base), ("mems-consumer-tuned", tuned)):
            res = run_sets(fl, model, sets, JUDGE_SEEDS if not quick else JUDGE_SEEDS[:1])
            all_res[(fl.which, mname)] = res
            for dur in sorted({r["dur"] for r in res}):
                rr = [r for r in res if r["dur"] == dur]
                rows.append(
                    [
                        fl.which,
                        mname,
                        f"{dur:.0f}",
                        str(len(rr)),
                        fmt(np.median([r["f_max"] for r in rr])),
                        fmt(max(r["f_max"] for r in rr)),
                        fmt(np.median([r["s_max"] for r in rr])),
                        fmt(max(r["s_max"] for r in rr)),
                        fmt(np.median([r["v_max"] for r in rr])),
                        fmt(np.median([r["nees"] for r in rr])),
                        fmt(np.median([r["dr_max"] for r in rr])),
                    ]
                )
                numbers[f"{fl.which}/{mname}/{dur:.0f}s"] = dict(
                    filter_max_median=float(np.median([r["f_max"] for r in rr])),
                    filter_max_worst=float(max(r["f_max"] for r in rr)),
                    smoother_max_median=float(np.median([r["s_max"] for r in rr])),
                    smoother_max_worst=float(max(r["s_max"] for r in rr)),
                )
    md.append(
        table(
            [
                "set",
                "model",
                "outage [s]",
                "n",
                "filter max h-err median [m]",
                "worst [m]",
                "smoother max h-err median [m]",
                "worst [m]",
                "filter max v-err median [m]",
                "err/σ_h (filter)",
                "no-INS extrapolation max [m]",
            ],
            rows,
        )
    )
    md.append(
        "\nn = outages × noise seeds. *h-err*: horizontal error; *max* over the RTK-fixed "
        "epochs inside the outage; *err/σ_h*: RMS over the outage of the filter's horizontal "
        "error divided by its own σ_h (1 = consistent). *No-INS extrapolation*: the last "
        "noisy fix carried on at its velocity (what the INS has to beat).\n"
    )
    # judgement lines
    for which in ("drive", "walk"):
        a = score(all_res[(which, "mems-consumer")])
        b = score(all_res[(which, "mems-consumer-tuned")])
        numbers[f"{which}/objective"] = {"mems-consumer": a, "mems-consumer-tuned": b}
        md.append(
            f"- {which}: objective (geometric mean of filter + smoother RMS) "
            f"{fmt(a[0])} m untuned → {fmt(b[0])} m tuned; consistency {fmt(a[1])} → {fmt(b[1])}."
        )
    checks.append(
        (
            "tuned preset not worse than the untuned one on the walk (held-out set)",
            score(all_res[("walk", "mems-consumer-tuned")])[0]
            <= 1.05 * score(all_res[("walk", "mems-consumer")])[0],
        )
    )
    # smoother better than filter
    for which in ("drive", "walk"):
        res = all_res[(which, "mems-consumer-tuned")]
        frac = float(np.mean([r["s_max"] <= r["f_max"] for r in res]))
        numbers[f"{which}/smoother_better_fraction"] = frac
        md.append(
            f"- {which}: the smoother's max error ≤ the filter's in {frac:.0%} of the outages."
        )
    md.append("")

    # figure: one drive placement, filter vs smoother error
    plt = pyplot()
    if plt is not None and ctx.figdir is not None:
        res = run_sets(drive, tuned, DRIVE_SETS[:1], JUDGE_SEEDS[:1])
        fig, axs = plt.subplots(1, len(res), figsize=(10, 2.8))
        for ax, r in zip(np.atleast_1d(axs), res, strict=False):
            ax.plot(r["t"] - r["start"], r["hf"], label="filter")
            ax.plot(r["t"] - r["start"], r["hs"], label="smoother")
            ax.plot(r["t"] - r["start"], r["sf"], "k:", label="filter σ_h")
            ax.set_title(f"drive outage {r['dur']:.0f} s at t={r['start']:.0f} s", fontsize=9)
            ax.set_xlabel("s into outage")
        np.atleast_1d(axs)[0].set_ylabel("horizontal error [m]")
        np.atleast_1d(axs)[0].legend(fontsize=7)
        md.append(save_fig(fig, ctx.figdir, "drive_outages.png", "drive outage errors"))
        md.append("")

    # ---- healthy runs: RTK as logged with floors; single-point without outages --------------
    md.append("### Healthy runs: β/F statistics\n")
    floors = [(p, v) for p in (0.1, 0.2, 0.3, 0.5, 1.0) for v in (0.02, 0.05, 0.1)]
    if quick:
        floors = [(0.2, 0.05), (0.3, 0.05)]
    fl_rows = []
    best_floor, best_err = None, math.inf
    for p, v in floors:
        m = with_gnss(tuned, p, v)
        rep = analyze_flight(
            drive.log, m, CycleOptions(filter=FilterOptions(gnss_sigma_floor=True))
        )
        bs = beta_stats(rep)
        bp = np.mean([bs[c][0] for c in POS_CH])
        bv = np.mean([bs[c][0] for c in VEL_CH])
        err = abs(math.log(bp)) + abs(math.log(bv))
        if err < best_err:
            best_floor, best_err = (p, v), err
        fl_rows.append(["drive", f"{p:g} / {v:g}", fmt(bp), fmt(bv), rep.summary()["state"]])
    p, v = best_floor
    numbers["rtk_floor"] = {"pos_m": p, "vel_mps": v}
    md.append(
        "The RTK logs declare σ ≈ 1 cm / 1 cm/s, which ignores lever-arm, timing and "
        "multipath errors between the antenna and the IMU. The GNSS-σ floor (same on N, E, "
        "D) was tuned on the drive for window-mean β of the position and velocity "
        "channels near 1 (minimum |ln β̄_pos| + |ln β̄_vel|), IMU part `mems-consumer-tuned`:\n"
    )
    md.append(
        table(["set", "floor pos [m] / vel [m/s]", "β̄ pos", "β̄ vel", "flight state"], fl_rows)
    )
    md.append(f"\nChosen floor: {p:g} m / {v:g} m/s. Full statistics of the healthy runs:\n")
    rows = []
    runs = [
        ("drive", "RTK, no floor", drive.log, tuned, False),
        ("drive", f"RTK, floor {p:g}/{v:g}", drive.log, with_gnss(tuned, p, v), True),
        ("drive", "RTK, floor 2.5/0.1 (mems-consumer GNSS)", drive.log, tuned, True),
        (
            "drive",
            f"RTK, floor {p:g}/{v:g}, IMU time offset −0.125 s (author's)",
            read_any(rtklib_zip(tmp, "drive", -0.125)),
            with_gnss(tuned, p, v),
            True,
        ),
        ("walk", f"RTK, floor {p:g}/{v:g} (held out)", walk.log, with_gnss(tuned, p, v), True),
        ("walk", "RTK, floor 2.5/0.1", walk.log, tuned, True),
    ]
    for which, fl in (("drive", drive), ("walk", walk)):
        sp = degrade_gnss(
            fl.log, fl.ref, seed=31, outages=[], sigma_pos=SP_SIGMA_POS, sigma_vel=SP_SIGMA_VEL
        )
        runs.append((which, "single point 1 Hz (simulated noise), no outage", sp, tuned, False))
    for which, what, log, m, floor in runs:
        rep = analyze_flight(log, m, CycleOptions(filter=FilterOptions(gnss_sigma_floor=floor)))
        bs = beta_stats(rep)
        s = rep.summary()
        numbers[f"healthy/{which}/{what}"] = {c: bs[c][0] for c in bs} | {"state": s["state"]}
        rows.append(
            [which, what]
            + [f"{fmt(bs[c][0])} / {fmt(bs[c][1])}" for c in POS_CH + VEL_CH]
            + [
                s["state"]
                + (
                    f" ({', '.join(s['failed'] + s['degraded'])})"
                    if s["failed"] or s["degraded"]
                    else ""
                )
            ]
        )
    md.append(
        table(
            ["set", "GNSS", *[f"{c[5:]} β̄ / F_max" for c in POS_CH + VEL_CH], "cycle verdict"],
            rows,
        )
    )
    md.append(
        "\nβ̄ = mean of β over the flight, F_max = largest window (N = 30) mean; for a "
        "consistent filter β̄ ≈ 1 and F stays below η²_N. The verdict lists the units "
        "the cycle calls failed/degraded (the drive's IMU and GNSS are healthy, so any "
        "entry there is a false alarm of this configuration).\n"
    )
    hd = numbers[f"healthy/drive/RTK, floor {p:g}/{v:g}"]
    ht = numbers[f"healthy/drive/RTK, floor {p:g}/{v:g}, IMU time offset −0.125 s (author's)"]
    hw = numbers[f"healthy/walk/RTK, floor {p:g}/{v:g} (held out)"]
    md.append(
        "Notes on these numbers (honest reading):\n\n"
        "- Single-point GNSS with simulated white noise (known σ): the drive's β̄ are "
        "1.0–1.3 and the cycle calls the drive serviceable — the INS model fits this real IMU. "
        "The same on the walk gives velocity β̄ 2–3.5 and a gyro_z failure: see below.\n"
        f"- RTK as logged: no single σ floor makes the drive consistent. The chosen floor "
        f"gives β̄ ≈ 1 on average (pos_n {fmt(hd['gnss_pos_n'])}, vel_n {fmt(hd['gnss_vel_n'])}) "
        "but the window statistic still fails in stretches (F_max in the table): the "
        "RTK-vs-INS misfit is time-correlated (turns: lever arm/timing/antenna phase "
        "centre), not white, so a floor cannot make it pass. Only 0.5 m / 0.1 m/s and "
        "above gives a serviceable verdict, with β̄ well below 1.\n"
        f"- The author's IMU time offset −0.125 s (`imu_time_offset_s`) makes the velocity "
        f"channels worse here (vel_n β̄ {fmt(hd['gnss_vel_n'])} → {fmt(ht['gnss_vel_n'])}); "
        "the sign convention of the author's `imu_t_off` relative to the reader's option "
        "was not verified.\n"
        f"- Held-out walk with the drive's floor: position β̄ {fmt(hw['gnss_pos_n'])} (floor "
        f"too large for a 1.8 m/s walk) but velocity β̄ {fmt(hw['gnss_vel_n'])}: the floor "
        "tuned on a car does not transfer to a handheld walk. The walk's gyro_z is called "
        "failed in every configuration, from t ≈ 0.1 s; adding scale-factor states "
        "(σ 1 %) does not remove it (measured while writing this study: F_S 22.0 → 19.9 "
        "against a tolerance of 12.6). Likely cause (not proven): the initial heading — "
        "the reader has none for the walk (it never reaches its 3 m/s course threshold and "
        "falls back to gyrocompassing, meaningless for MEMS gyros); this study re-reads "
        "it with a 1 m/s threshold, which assumes the handheld unit's x axis points along "
        "the walking direction. A heading error at t = 0 is absorbed by the gyro_z bias state.\n"
        "- 60 s outages: the filter's error reaches hundreds of metres (free-inertial "
        "consumer MEMS), no better than extrapolating the last fix; the smoother, which "
        "has the fixes after the outage, stays at a few metres to ~25 m.\n"
    )
    numbers["runtime_s"] = time.time() - t0
    return Section(NAME, "\n".join(md), numbers, checks)
