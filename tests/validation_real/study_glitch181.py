"""Study 2: ArduPilot 181.BIN, a real GNSS fault (~92-160 s boot), against the autopilot's own
ERR events (independent evidence, read with pymavlink, not through the reader)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from vr_common import DATA, Section, fmt, pyplot, save_fig, table

from navhealth.cycle import CycleOptions, analyze_flight
from navhealth.estimation import FilterOptions
from navhealth.flightlog import read_any
from navhealth.sensor_model import SENSORS, SensorModel, load_model

NAME = "glitch181"
LOG = DATA / "ardupilot-erlerobot-logs/pxf/copter/26-11-2014/181.BIN"
SUBSYS = {11: "GPS", 7: "GPS failsafe", 12: "crash check", 16: "EKF check"}
GNSS_CH = ("gnss_pos_n", "gnss_pos_e", "gnss_pos_d", "gnss_vel_n", "gnss_vel_e", "gnss_vel_d")


def plan(quick: bool) -> dict:
    return {"cpu_s": 20.0}


def autopilot_events(path: Path) -> dict:
    """ERR and EV events with boot time [s] (the 2014 messages carry no time: the time of the
    last IMU sample before them in the file is used), and EKF1 + GPS velocity for comparison."""
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(path))
    t_last = np.nan
    err, ev, ekf, gps = [], [], [], []
    while True:
        msg = m.recv_match(type=["IMU", "ERR", "EV", "EKF1", "GPS"])
        if msg is None:
            break
        ty = msg.get_type()
        if ty == "IMU":
            t_last = msg.TimeMS / 1000.0
        elif ty == "ERR":
            err.append((t_last, int(msg.Subsys), int(msg.ECode)))
        elif ty == "EV":
            ev.append((t_last, int(msg.Id)))
        elif ty == "EKF1":
            ekf.append((msg.TimeMS / 1000.0, msg.VN, msg.VE, msg.VD))
        elif ty == "GPS" and msg.Status >= 3:
            gps.append((msg.T / 1000.0, msg.Spd, msg.GCrs, msg.VZ))
    m.close()
    if getattr(m, "filehandle", None) is not None:
        m.filehandle.close()  # DFReader keeps its own handle open
    return {"err": err, "ev": ev, "ekf": np.array(ekf), "gps": np.array(gps)}


def glitch_intervals(err, t_end: float) -> list[tuple[float, float]]:
    """[start, end) of each ERR GPS glitch (Subsys 11 ECode 2 until the next ECode 0)."""
    out, start = [], None
    for t, sub, code in err:
        if sub != 11:
            continue
        if code == 2 and start is None:
            start = t
        elif code == 0 and start is not None:
            out.append((start, t))
            start = None
    if start is not None:
        out.append((start, t_end))
    return out


def gps_vs_ekf_velocity(ev: dict, t_max: float) -> np.ndarray:
    """RMS of (GPS velocity from Spd/GCrs/VZ) - (EKF1 velocity) per NED axis, boot t < t_max."""
    g, e = ev["gps"], ev["ekf"]
    g = g[g[:, 0] < t_max]
    crs = np.radians(g[:, 2])
    vg = np.column_stack([g[:, 1] * np.cos(crs), g[:, 1] * np.sin(crs), g[:, 3]])
    ve = np.column_stack([np.interp(g[:, 0], e[:, 0], e[:, k]) for k in (1, 2, 3)])
    return np.sqrt(np.mean((vg - ve) ** 2, axis=0))


def verdict(rep, intervals, t0_boot: float) -> dict:
    """What the cycle says, and how its flagged GNSS times compare with the ERR intervals."""
    s = rep.summary()
    imu_blamed = [k for k in SENSORS if rep.sensors[k]["state"] != "serviceable"]
    gnss = rep.sensors["gnss"]
    iv = [(a - t0_boot, b - t0_boot) for a, b in intervals]
    gl = np.array([g["t_s"] for g in rep.glitches if g["channel"] in GNSS_CH])
    first = iv[0][0] if iv else np.inf
    span = (iv[0][0] - 1.0, iv[-1][1] + 1.0) if iv else (np.inf, np.inf)
    inside = ((gl >= span[0]) & (gl <= span[1])) if len(gl) else np.zeros(0, bool)
    hit = [bool(((gl >= a - 1.0) & (gl <= b + 1.0)).any()) for a, b in iv]
    rec = rep.record
    pre = rec.t < first
    pre_beta = {
        c: float(np.mean(rec.beta[pre & (rec.used[:, rec.channel(c)] == 1), rec.channel(c)]))
        for c in GNSS_CH
    }
    onsets = [rep.channels[c]["onset_s"] for c in GNSS_CH if c in rep.channels]
    onsets = [o for o in onsets if o is not None]
    return dict(
        state=s["state"],
        failed=s["failed"],
        degraded=s["degraded"],
        imu_blamed=imu_blamed,
        gnss_state=gnss["state"],
        gnss_onset=gnss["onset_s"],
        channel_states={c: rep.channels[c]["state"] for c in GNSS_CH if c in rep.channels},
        channel_onset_min=min(onsets) if onsets else None,
        pos_onset=min(
            (
                rep.channels[c]["onset_s"]
                for c in GNSS_CH[:3]
                if rep.channels[c]["onset_s"] is not None
            ),
            default=None,
        ),
        n_glitches=int(len(gl)),
        frac_in_fault=float(inside.mean()) if len(gl) else float("nan"),
        n_before_fault=int((gl < first - 1.0).sum()) if len(gl) else 0,
        intervals_hit=f"{sum(hit)} of {len(hit)}",
        explained=any(
            e.get("note") == "explained by an IMU sensor failure" for e in gnss["evidence"]
        ),
        F_S={k: rep.sensors[k]["F_S_max"] for k in SENSORS},
        F_S_tol={k: rep.sensors[k]["tolerances"]["F_S_failed"] for k in SENSORS},
        pre_fault_beta_mean=pre_beta,
        imu_onsets={k: rep.sensors[k]["onset_s"] for k in imu_blamed},
    )


def _boot(x: float | None, t0: float) -> str:
    return "—" if x is None else f"{x + t0:.1f}"


def with_vel_sigma(base: SensorModel, v: float) -> SensorModel:
    d = base.to_dict()
    d["gnss"]["vel_sigma_mps"] = [v, v, 2 * v]
    d["name"] = f"{base.name}, GNSS vel σ {v:g} m/s"
    return SensorModel.model_validate(d)


def run(ctx) -> Section:
    t_start = time.time()
    log = read_any(LOG)
    t0 = float(log.manifest.extra["file_clock_start_s"])  # boot s at t = 0
    ev = autopilot_events(LOG)
    intervals = glitch_intervals(ev["err"], t0 + log.duration_s)
    base = load_model("mems-consumer")
    md = ["## 2. ArduPilot 181.BIN: a real GNSS fault against the autopilot's ERR events\n"]
    md.append(
        f"Log: {log.duration_s:.1f} s (boot {t0:.2f}–{t0 + log.duration_s:.2f} s), "
        f"{len(log.imu.t)} IMU samples ({log.manifest.imu_rate_hz:.0f} Hz), {len(log.gnss.t)} "
        "GPS fixes (5 Hz, no σ fields: the model's GNSS σ is used). Times below are **boot "
        "seconds** (the autopilot's clock; log t = boot − "
        f"{t0:.2f} s). ERR/EV messages of the 2014 layout carry no time; each gets the time of "
        "the last IMU sample before it in the file (≤ 20 ms early).\n"
    )
    rows = []
    for t, sub, code in ev["err"]:
        rows.append([f"{t:.2f}", f"{sub} ({SUBSYS.get(sub, '?')})", str(code)])
    md.append("Autopilot ERR events (pymavlink, independent of the reader):\n")
    md.append(table(["boot t [s]", "Subsys", "ECode"], rows))
    md.append(
        "\nEV events: "
        + ", ".join(
            f"Id {i} at {t:.1f} s" if np.isfinite(t) else f"Id {i} before the first IMU sample"
            for t, i in ev["ev"]
        )
        + f". GPS glitch intervals (ECode 2 → next ECode 0): {len(intervals)}, first at "
        f"{intervals[0][0]:.1f} s, last ending {intervals[-1][1]:.1f} s; "
        f"{sum(b - a for a, b in intervals):.1f} s in glitch in total.\n"
    )
    first_fault = intervals[0][0]
    rms = gps_vs_ekf_velocity(ev, first_fault)
    md.append(
        f"Before the first glitch ({t0:.0f}–{first_fault:.0f} s) the GPS velocity (NED from "
        f"Spd, GCrs, VZ) differs from the autopilot's own EKF1 velocity by RMS "
        f"{fmt(rms[0])} / {fmt(rms[1])} / {fmt(rms[2])} m/s (N/E/D): the 5 Hz "
        "speed/course velocity of a hovering copter is far noisier (and lags) than the "
        "0.1/0.1/0.2 m/s of the `mems-consumer` GNSS block.\n"
    )
    runs = [
        ("A: as the service runs it (`mems-consumer`, default options)", base, FilterOptions()),
        ("B: GNSS vel σ 0.5 m/s", with_vel_sigma(base, 0.5), FilterOptions()),
        ('C: `robust="reject"`', base, FilterOptions(robust="reject")),
        (
            'D: GNSS vel σ 0.5 m/s + `robust="reject"`',
            with_vel_sigma(base, 0.5),
            FilterOptions(robust="reject"),
        ),
    ]
    rows = []
    numbers: dict = {"err_intervals": intervals, "gps_minus_ekf_rms": rms.tolist()}
    reps = {}
    for label, model, fo in runs:
        rep = analyze_flight(log, model, CycleOptions(filter=fo))
        v = verdict(rep, intervals, t0)
        reps[label[0]] = (rep, v)
        numbers[label[0]] = v

        def boot(x):
            return _boot(x, t0)

        rows.append(
            [
                label,
                v["gnss_state"] + (" (explained away by IMU)" if v["explained"] else ""),
                boot(v["gnss_onset"]),
                boot(v["pos_onset"]),
                ", ".join(f"{k} from {boot(v['imu_onsets'][k])}" for k in v["imu_blamed"])
                or "none",
                f"{max(v['F_S'][k] / v['F_S_tol'][k] for k in SENSORS):.2g}",
                str(v["n_glitches"]),
                f"{v['frac_in_fault']:.0%}",
                v["intervals_hit"],
            ]
        )
    md.append("What the cycle says (boot seconds):\n")
    md.append(
        table(
            [
                "run",
                "GNSS unit",
                "GNSS onset",
                "first pos-channel violation",
                "IMU sensors blamed",
                "max F_S / tolerance (IMU)",
                "GNSS glitches flagged",
                "of them inside the fault span",
                "ERR intervals with a flagged glitch (±1 s)",
            ],
            rows,
        )
    )
    a = numbers["A"]
    d = numbers["D"]
    md.append(
        "\n*Fault span* = first ERR glitch − 1 s … last glitch clear + 1 s. The GNSS "
        "position channels (which do not depend on the velocity model) violate first at "
        f"{_boot(a['pos_onset'], t0)} s in run A, "
        f"against the autopilot's first GPS-glitch ERR at {first_fault:.1f} s.\n"
    )
    md.append(
        "**Finding (run A, what the product does today): "
        + (
            f"an IMU sensor is blamed ({', '.join(a['imu_blamed'])}) and the GNSS unit is "
            "called serviceable"
            if a["imu_blamed"]
            else "no IMU sensor is blamed"
        )
        + ".** Why, measured: (1) before the fault the velocity channels already run at "
        "β̄ = "
        + " / ".join(fmt(a["pre_fault_beta_mean"][c], 1) for c in GNSS_CH[3:])
        + " (N/E/D; position channels "
        + " / ".join(fmt(a["pre_fault_beta_mean"][c], 2) for c in GNSS_CH[:3])
        + "): the speed/course velocity differs from EKF1 by "
        + f"{fmt(min(rms))}–{fmt(max(rms))} m/s RMS against the model's 0.1/0.1/0.2 m/s, "
        "so velocity windows violate from the first minute and an "
        "accelerometer bias absorbs the misfit; (2) during the fault (altitude jumps of "
        "hundreds of metres, speed to 72 m/s) the Huber weights only scale the variance, "
        "so the fault still drives all six IMU bias states: every IMU F_S exceeds its "
        "tolerance by the same order (smeared through coupling), the isolation picks one, "
        "and `diagnostics.decision.aiding_decisions` then declares every GNSS channel "
        "violation *explained by an IMU sensor failure* — whatever came first.\n"
    )
    md.append(
        "Configuration that works on this log (run D): a realistic velocity σ for "
        'speed/course GNSS velocity and `robust="reject"` '
        f"→ GNSS {d['gnss_state']} from {_boot(d['gnss_onset'], t0)} s, "
        f"IMU blamed: {', '.join(d['imu_blamed']) or 'none'}. Proposed code fixes (not made — "
        "diagnostics/estimation are not this study's files): (a) in `aiding_decisions`, "
        "explain a GNSS channel away only when the blamed IMU sensor's onset precedes the "
        "channel's onset *and* the GNSS position channels are not failed (an IMU fault "
        "reaches position only through velocity, seconds later; here the position channels "
        "fail first, at the fault); (b) treat 'all six IMU F_S over tolerance within one "
        "window' as the signature of absorbed aiding errors, not of an IMU fault; (c) for "
        "logs whose GNSS velocity is speed/course (ArduPilot 2014 `GPS`, no accuracy "
        "fields) use a velocity σ of ~0.5 m/s (reader could put it into sigma_vel) and "
        "reject β > β_gross updates instead of down-weighting them.\n"
    )
    # figure
    plt = pyplot()
    if plt is not None and ctx.figdir is not None:
        rep = reps["A"][0]
        rec = rep.record
        fig, ax = plt.subplots(figsize=(9, 3))
        for c in ("gnss_pos_d", "gnss_vel_n"):
            j = rec.channel(c)
            u = rec.used[:, j] == 1
            ax.semilogy(rec.t[u] + t0, np.maximum(rec.beta[u, j], 1e-4), ".", ms=2, label=c)
        for a_, b_ in intervals:
            ax.axvspan(a_, b_, color="red", alpha=0.15)
        gl = [g["t_s"] + t0 for g in rep.glitches if g["channel"] in GNSS_CH]
        ax.plot(gl, np.full(len(gl), 2e4), "k|", ms=6, label="flagged glitches")
        ax.axhline(1 + 3 * np.sqrt(2), color="gray", lw=0.8)
        ax.set_xlabel("boot time [s]")
        ax.set_ylabel("β (run A)")
        ax.legend(fontsize=7, loc="lower right")
        ax.set_title(
            "181.BIN: β per GNSS update; red = autopilot ERR GPS-glitch intervals", fontsize=9
        )
        md.append(save_fig(fig, ctx.figdir, "ardupilot181_beta.png", "181 beta vs ERR"))
        md.append("")
    checks = [
        (
            "181: GNSS channels flagged failed at the fault (position-channel onset within 10 s "
            "of the first ERR glitch), run A",
            a["pos_onset"] is not None and abs(a["pos_onset"] + t0 - first_fault) <= 10.0,
        ),
        ("181: no IMU sensor blamed, run A (as the service runs it)", not a["imu_blamed"]),
        (
            "181: no IMU sensor blamed and GNSS failed, run D",
            not d["imu_blamed"] and d["gnss_state"] == "failed",
        ),
    ]
    numbers["runtime_s"] = time.time() - t_start
    return Section(NAME, "\n".join(md), numbers, checks)
