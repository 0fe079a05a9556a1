"""Study 3: the eight ArduCopter logs that appear to come from one quadcopter over five weeks
(same firmware build 834f90e8, same field, near-identical INS_ACCSCAL; SOURCE.md "Selection"):
the cycle per flight with one model, the identified parameters across flights, and the same
flights uploaded through the service as one tail (trend endpoint)."""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from vr_common import DATA, ROOT, Section, fmt, pyplot, save_fig, table

from navhealth.cycle import analyze_flight
from navhealth.flightlog import read_any
from navhealth.sensor_model import SENSORS, load_model

NAME = "fleet"
BASE = DATA / "ardupilot-erlerobot-logs/pxf/copter"
FLIGHTS = [
    "10-11-2014/103.BIN",
    "10-11-2014/104.BIN",
    "10-11-2014/105.BIN",
    "14-11-2014/118.BIN",
    "17-11-2014/119.BIN",
    "26-11-2014/181.BIN",
    "5-12-2014/218.BIN",
    "15-12-2014/16.BIN",
]
MODEL = "mems-consumer"
TAIL = "ERLE-QUAD-1"
METRICS = ("bias_mean", "F_S_max", "identified.sigma", "identified.tau_s")


def _ratio(e: dict) -> float:
    """F_S_max / failed tolerance (NaN when the sensor was never testable)."""
    v = e["F_S_max"]
    return float("nan") if v is None else v / e["F_S_tol"]


def plan(quick: bool) -> dict:
    return {"cpu_s": 60.0 if quick else 120.0}


def direct(quick: bool) -> list[dict]:
    """Cycle per flight in this process (default CycleOptions, as the service runs it)."""
    model = load_model(MODEL)
    out = []
    for rel in FLIGHTS[:3] if quick else FLIGHTS:
        log = read_any(BASE / rel)
        rep = analyze_flight(log, model)
        j = rep.to_json()
        row = {
            "file": rel,
            "start_utc": log.manifest.start_utc,
            "duration_s": log.duration_s,
            "summary": j["summary"],
            "sensors": {},
        }
        for s in SENSORS:
            e = j["sensors"][s]
            ident = e.get("identified") or {}
            row["sensors"][s] = {
                "state": e["state"],
                "F_S_max": e["F_S_max"],
                "F_S_tol": e["tolerances"]["F_S_failed"],
                "bias_mean": e["bias_mean"],
                "sigma": ident.get("sigma"),
                "tau_s": ident.get("tau_s"),
                "quality": ident.get("quality"),
                "reason": e.get("identified_reason"),
            }
        row["gnss"] = j["sensors"]["gnss"]["state"]
        out.append(row)
    return out


def through_service(quick: bool) -> dict:
    """Upload the flights as one tail on a temporary SQLite service; read the trends."""
    sys.path.insert(0, str(ROOT))
    from fastapi.testclient import TestClient
    from tests.api.helpers import auth, make_org, new_database, service_settings, wait_job

    from navhealth.main import create_app

    tmp = Path(tempfile.mkdtemp(prefix="nh-vr-svc-"))
    url, _drop = new_database("sqlite", tmp)
    settings = service_settings(url, tmp / "data", job_stale_s=120.0)
    _, key = make_org(url)
    app = create_app(settings)
    out: dict = {"uploads": [], "trends": {}}
    files = FLIGHTS[:3] if quick else FLIGHTS
    with TestClient(app) as client:
        for rel in files:
            data = (BASE / rel).read_bytes()
            fid = "erle-" + rel.replace("/", "-").removesuffix(".BIN")
            r = client.post(
                "/api/v1/flights",
                files={"file": (Path(rel).name, data, "application/octet-stream")},
                data={"tail": TAIL, "flight_id": fid, "model": MODEL},
                headers=auth(key),
            )
            if r.status_code not in (200, 201, 202):
                out["uploads"].append((rel, r.status_code, r.text[:300]))
                continue
            job = wait_job(client, key, r.json()["job"], timeout=300.0)
            out["uploads"].append((rel, job["status"], job.get("error")))
        for s in SENSORS:
            for metric in METRICS:
                r = client.get(
                    f"/api/v1/aircraft/{TAIL}/trends",
                    params={"sensor": s, "metric": metric},
                    headers=auth(key),
                )
                out["trends"][(s, metric)] = (
                    r.json()
                    if r.status_code == 200
                    else {"error": r.status_code, "text": r.text[:200]}
                )
    return out


def run(ctx) -> Section:
    t0 = time.time()
    rows = direct(ctx.quick)
    md = ["## 3. One quadcopter over five weeks: eight ArduCopter logs\n"]
    md.append(
        "Logs (SOURCE.md, inferred as one vehicle: same build 834f90e8, same field, "
        "INS_ACCSCAL ≈ [1.0053, 0.9987–0.9991, 0.992]): "
        + ", ".join(f"`{r['file']}`" for r in rows)
        + f". Model `{MODEL}` for every flight, default `CycleOptions` (what the service "
        "runs); the logs carry no GNSS σ, so the model's GNSS block is used.\n"
    )
    hdr = ["flight (UTC start)", "dur [s]", "verdict"] + [s for s in SENSORS]
    t_state = [
        [
            f"{r['file'].split('/')[1]} ({r['start_utc'][:16]})",
            f"{r['duration_s']:.0f}",
            r["summary"]["state"]
            + (
                f" ({', '.join(r['summary']['failed'] + r['summary']['degraded'])})"
                if r["summary"]["failed"] or r["summary"]["degraded"]
                else ""
            ),
        ]
        + [
            f"{fmt(r['sensors'][s]['bias_mean'], 3 if s.startswith('accel') else 4)} / "
            f"{fmt(_ratio(r['sensors'][s]), 2)}"
            for s in SENSORS
        ]
        for r in rows
    ]
    md.append(
        "Per flight: `bias_mean` (smoothed bias, m/s² or rad/s) / `F_S_max` ÷ its failed "
        "tolerance (> 1 = over tolerance):\n"
    )
    md.append(table(hdr, t_state))
    t_id = []
    for r in rows:
        cells = []
        for s in SENSORS:
            e = r["sensors"][s]
            if e["sigma"] is None:
                cells.append("— (" + (e["reason"] or "not identified")[:40] + ")")
            else:
                cells.append(f"{fmt(e['sigma'], 4)} / {fmt(e['tau_s'], 0)} ({e['quality']})")
        t_id.append([r["file"].split("/")[1]] + cells)
    md.append(
        "\nIdentified Gauss–Markov parameters per flight, `identified.sigma` / `tau_s` [s] "
        "(quality):\n"
    )
    md.append(table(["flight"] + list(SENSORS), t_id))
    # spread across flights
    spread = []
    numbers: dict = {"flights": rows}
    for s in SENSORS:
        b = np.array([r["sensors"][s]["bias_mean"] for r in rows])
        sg = np.array(
            [r["sensors"][s]["sigma"] for r in rows if r["sensors"][s]["sigma"] is not None]
        )
        over = sum(_ratio(r["sensors"][s]) > 1.0 for r in rows)
        spread.append(
            [
                s,
                fmt(float(np.mean(b)), 4),
                fmt(float(np.std(b, ddof=1)) if len(b) > 1 else None, 4),
                fmt(float(np.min(b)), 4),
                fmt(float(np.max(b)), 4),
                f"{fmt(float(np.min(sg)), 4)}–{fmt(float(np.max(sg)), 4)}" if len(sg) else "—",
                f"{over} of {len(rows)}",
            ]
        )
    md.append("\nAcross the flights:\n")
    md.append(
        table(
            [
                "sensor",
                "bias_mean mean",
                "sd between flights",
                "min",
                "max",
                "identified σ range",
                "flights with F_S over the failed tolerance",
            ],
            spread,
        )
    )
    n_id = sum(r["sensors"][s]["sigma"] is not None for r in rows for s in SENSORS)
    n_fail = sum(r["summary"]["state"] == "failed" for r in rows)
    md.append(
        "\nReading: the smoothed accelerometer biases swing by metres per second squared "
        "between flights of the same airframe (sd between flights in the table) — "
        "physically implausible for a calibrated MPU-class part whose ArduPilot "
        "calibration did not change. They are the filter absorbing model misfit: the 2014 "
        "logs carry 50 Hz filtered IMU samples (not increments; vibration aliasing) and "
        "speed/course GNSS velocity without σ, ~0.5–0.8 m/s RMS off the autopilot's EKF "
        f"(section 2). {n_fail} of {len(rows)} flights end `failed`, mostly on IMU sensors, "
        "including flights without any GPS ERR event (103 and 104 log only a crash-check "
        "ERR, 218 none), so these verdicts are most likely false alarms of the "
        "`mems-consumer` model on this data, not findings about the "
        f"vehicle. Only {n_id} of {6 * len(rows)} sensor-flights could be identified "
        "(records of 23–335 s against τ ≈ 100 s: 'record shorter than 2 correlation "
        "times'), so the identified σ/τ carry no trend. The quiet flights (16.BIN, "
        "218.BIN: F_S/tolerance ≤ 1.6) give the only plausible bias levels: "
        "≤ 0.2 m/s² and ≤ 0.005 rad/s.\n"
    )
    plt = pyplot()
    if plt is not None and ctx.figdir is not None:
        fig, axs = plt.subplots(1, 3, figsize=(11, 3))
        x = np.arange(len(rows))
        labels = [r["file"].split("/")[1].removesuffix(".BIN") for r in rows]
        for s in SENSORS[:3]:
            axs[0].plot(x, [r["sensors"][s]["bias_mean"] for r in rows], "o-", label=s)
        for s in SENSORS[3:]:
            axs[1].plot(x, [r["sensors"][s]["bias_mean"] for r in rows], "o-", label=s)
        for s in SENSORS:
            axs[2].semilogy(x, [_ratio(r["sensors"][s]) for r in rows], "o-", label=s)
        axs[2].axhline(1.0, color="k", lw=0.8)
        for ax, title in zip(
            axs,
            ("accel bias_mean [m/s²]", "gyro bias_mean [rad/s]", "F_S_max / failed tolerance"),
            strict=True,
        ):
            ax.set_xticks(x, labels, fontsize=7)
            ax.set_title(title, fontsize=9)
            ax.legend(fontsize=6)
        axs[1].set_xlabel("flight (chronological, 10 Nov – 15 Dec 2014)")
        md.append("")
        md.append(save_fig(fig, ctx.figdir, "fleet_trends.png", "trends over the eight flights"))
    md.append("")

    # ---- service path --------------------------------------------------------------------
    md.append("### Through the service (one tail, trend endpoint)\n")
    try:
        svc = through_service(ctx.quick)
    except Exception as exc:  # the service stack is optional for this study
        md.append(f"The service path was **not exercised**: {type(exc).__name__}: {exc}.\n")
        svc = None
    checks: list[tuple[str, bool]] = []
    if svc is not None:
        ok = [u for u in svc["uploads"] if u[1] == "succeeded"]
        md.append(
            f"A temporary SQLite database (migrated), the real app (`navhealth.main.create_app`, "
            f"local process pool) and an API key; each `.BIN` uploaded as-is with form fields "
            f"tail `{TAIL}`, flight_id, model `{MODEL}`. Jobs: "
            + ", ".join(
                f"{Path(u[0]).name} {u[1]}" + (f" ({u[2]})" if u[2] else "") for u in svc["uploads"]
            )
            + ".\n"
        )
        # compare the service's trend values with the direct run
        diffs, n_pts, rows_t = [], 0, []
        for s in SENSORS:
            tr = svc["trends"][(s, "bias_mean")]
            pts = tr.get("points", []) if isinstance(tr, dict) else []
            n_pts += len(pts)
            vals = [p["value"] for p in pts]
            for p, r in zip(pts, rows, strict=False):
                if p["value"] is not None:
                    diffs.append(abs(p["value"] - r["sensors"][s]["bias_mean"]))
            trf = svc["trends"][(s, "F_S_max")]
            rows_t.append(
                [
                    s,
                    str(len(pts)),
                    ", ".join(fmt(v, 4) for v in vals),
                    fmt(trf.get("tolerance") if isinstance(trf, dict) else None, 2),
                    ", ".join(str(p.get("state")) for p in pts),
                ]
            )
        md.append(
            "`GET /api/v1/aircraft/{tail}/trends?sensor=…&metric=bias_mean` (points in flight "
            "order; tolerance from `metric=F_S_max`):\n"
        )
        md.append(
            table(["sensor", "points", "bias_mean values", "F_S tolerance", "states"], rows_t)
        )
        other = {
            m: sum(len(svc["trends"][(s, m)].get("points", [])) for s in SENSORS)
            for m in METRICS[1:]
        }
        tol_svc = svc["trends"][("accel_x", "F_S_max")].get("tolerance")
        tol_rep = rows[-1]["sensors"]["accel_x"]["F_S_tol"]
        if tol_svc is not None and abs(tol_svc - tol_rep) < 1e-9:
            md.append(
                f"\nThe endpoint's `tolerance` for `F_S_max` (accel_x {fmt(tol_svc, 2)}) is the "
                "sensor's F_S failed tolerance of the latest flight's report.\n"
            )
        else:
            md.append(
                f"\nNote: the endpoint's `tolerance` for accel_x `F_S_max` is {fmt(tol_svc, 2)}, "
                f"not the sensor's F_S failed tolerance {fmt(tol_rep, 2)} of the latest report "
                "(`fleet.repository._tolerance`; a defect of that module).\n"
            )
        md.append(
            "\nOther metrics read: "
            + ", ".join(f"`{m}` {n} points" for m, n in other.items())
            + (f". Largest |service − direct| bias_mean: {max(diffs):.2e}" if diffs else "")
            + ".\n"
        )
        checks.append(
            (
                f"fleet: all {len(svc['uploads'])} uploads analysed by the service",
                len(ok) == len(svc["uploads"]),
            )
        )
        checks.append(
            (
                "fleet: service trend = direct cycle (bias_mean, |diff| < 1e-9)",
                bool(diffs) and max(diffs) < 1e-9,
            )
        )
        numbers["service"] = {
            "uploads": svc["uploads"],
            "max_diff": max(diffs) if diffs else None,
            "points": n_pts,
        }
    numbers["runtime_s"] = time.time() - t0
    return Section(NAME, "\n".join(md), numbers, checks)
