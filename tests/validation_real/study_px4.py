"""Study 4: PX4 ULog samples read and analysed end to end (short logs: what the statistics can
and cannot support). Preset `mems-consumer`: the boards (Cube Orange, Pixhawk fmu-v3, fmu-v6c)
carry ICM-20xxx / BMI088 / MPU-6000 class consumer MEMS, which is what that preset describes."""

from __future__ import annotations

import time

import numpy as np
from vr_common import DATA, Section, fmt, table

from navhealth.cycle import analyze_flight
from navhealth.flightlog import read_any
from navhealth.sensor_model import SENSORS, load_model

NAME = "px4"
LOGS = (
    "px4-pyulog/test/sample_log_small.ulg",
    "px4-ulog-rs/tests/fixtures/esc_status_log.ulg",
    "px4-ulog-rs/tests/fixtures/quadrotor_local.ulg",
)
PRESET = "mems-consumer"


def plan(quick: bool) -> dict:
    return {"cpu_s": 5.0}


def analyse(rel: str, model=None) -> dict:
    """Read one ULog and run the cycle; ``error`` holds the reader's message when it refuses."""
    model = model or load_model(PRESET)
    path = DATA / rel
    try:
        log = read_any(path)
    except Exception as e:  # the reader's FlightLogError: reported, not raised
        return {"file": rel, "error": str(e)}
    try:
        rep = analyze_flight(log, model)
    except ValueError as e:  # the cycle refuses what it cannot analyse (e.g. a sparse IMU)
        return {"file": rel, "error": str(e), "T": log.duration_s, "n_imu": len(log.imu.t)}
    P = rep.smoothed.P_smooth_diag
    out = {
        "file": rel,
        "T": log.duration_s,
        "n_imu": len(log.imu.t),
        "imu_rate": log.manifest.imu_rate_hz,
        "n_gnss": len(log.gnss.t),
        "gnss_rate": float(1.0 / np.median(np.diff(log.gnss.t))),
        "summary": rep.summary(),
        "channels": {c: (v["beta_mean"], v["F_max"], v["state"]) for c, v in rep.channels.items()},
        "sensors": {},
        "window_s": rep.tolerances["window_s"],
    }
    for s, name in enumerate(SENSORS):
        e = rep.sensors[name]
        prior = model.axis(name).bias_sigma
        out["sensors"][name] = {
            "state": e["state"],
            "F_S_max": e["F_S_max"],
            "bias_mean": e["bias_mean"],
            "sigma_ratio_min": float(np.sqrt(P[:, 9 + s].min()) / prior),
            "identified": e.get("identified_reason") or "identified",
            "tau": model.axis(name).tau_s,
        }
    out["gnss_state"] = rep.sensors["gnss"]["state"]
    return out


def run(ctx) -> Section:
    t0 = time.time()
    model = load_model(PRESET)
    res = [analyse(r, model) for r in LOGS]
    md = ["## 4. PX4 ULog samples end to end\n"]
    md.append(
        f"Preset `{PRESET}` (the boards carry ICM-20xxx / BMI088 / MPU-6000 class consumer "
        "MEMS; no PX4 log here has a reference to tune on). Initial attitude: the reader's "
        "(first `vehicle_attitude`, the on-board EKF2). Default cycle options.\n"
    )
    rows = []
    for r in res:
        if "error" in r:
            who = "cycle refuses: " if "T" in r else "reader refuses: "
            rows.append([r["file"], "—", "—", "—", who + r["error"].split("\n")[-1]])
            continue
        rows.append(
            [
                r["file"],
                f"{r['T']:.1f}",
                f"{r['n_imu']} @ {r['imu_rate']:.1f} Hz",
                f"{r['n_gnss']} @ {r['gnss_rate']:.1f} Hz",
                f"{r['summary']['state']} (failed: {', '.join(r['summary']['failed']) or '—'})",
            ]
        )
    md.append(table(["log", "duration [s]", "IMU", "GNSS fixes", "cycle verdict"], rows))
    for r in res:
        if "error" in r:
            continue
        md.append(f"\n**{r['file']}** — channels (β̄ / F max / state):\n")
        md.append(
            table(
                ["channel", "β̄", "F max", "state"],
                [[c, fmt(b), fmt(f), s] for c, (b, f, s) in r["channels"].items()],
            )
        )
        md.append(
            "\nSensors (bias states; σ/prior = min over the flight of smoothed σ / prior σ):\n"
        )
        md.append(
            table(
                ["sensor", "state", "F_S max", "bias mean", "σ/prior (min)", "identification"],
                [
                    [
                        k,
                        v["state"],
                        fmt(v["F_S_max"]),
                        fmt(v["bias_mean"], 4),
                        fmt(v["sigma_ratio_min"]),
                        v["identified"],
                    ]
                    for k, v in r["sensors"].items()
                ],
            )  # fmt: skip
        )
    a, b = res[0], res[1]
    md.append(
        "\nWhat these statistics can and cannot support:\n\n"
        f"- Sensor-level F_S needs at least one backward window of {a['window_s']:.0f} s; "
        f"the logs span {a['T']:.1f} s and {b['T']:.1f} s, so F_S is empty (—) and every IMU "
        "sensor stays *serviceable by default*, not by evidence.\n"
        f"- Identification (σ, τ of the Gauss-Markov biases) needs T ≥ 2τ = "
        f"{2 * a['sensors']['accel_x']['tau']:.0f} s and ≥ 20 usable samples: refused on both "
        "(reason in the table). The bias means are the smoother's estimates, within the prior; "
        "σ/prior shows how far each was actually observed.\n"
        f"- Channel β̄ over {a['n_gnss']} fixes (≈ 1 window) is a consistency check of the "
        "GNSS σ against the INS, not a health verdict; sample_log_small's vertical velocity "
        f"(β̄ {fmt(a['channels']['gnss_vel_d'][0])}) is the ~1 s hop.\n"
        "- esc_status_log: the logging profile kept `sensor_combined` at ~8.6 Hz (each record a "
        "~4 ms average taken every ~100 ms, |acc| mean 13.8 m/s² from vibration). Increments "
        "built from it are not the vehicle's motion: before, the INS diverged within a second "
        "and the cycle blamed the GNSS; now the cycle refuses an IMU below 20 Hz with the "
        f"reason ({b.get('error', 'analysed')!s:.160}).\n"
        "- quadrotor_local: indoor, no fix on any of 926 GNSS records: refused with the reader's "
        "error above (IMU-only statistics are not part of the cycle).\n"
    )
    checks = [
        ("px4: sample_log_small analysed, no sensor failed", a.get("summary", {}).get("state")
         == "serviceable"),
        ("px4: quadrotor_local (no GNSS fix) refused with a reader error", "error" in res[2]),
        ("px4: esc_status_log (8.6 Hz IMU) refused by the cycle with its reason",
         "too sparse" in b.get("error", "")),
    ]  # fmt: skip
    return Section(NAME, "\n".join(md), {"results": res, "runtime_s": time.time() - t0}, checks)
