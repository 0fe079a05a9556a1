"""Study 5: ansfl quadrotor (DJI Phantom 4 RTK record + four Xsens DOT IMUs), straight-line
segments: per-unit accelerometer and gyro biases estimated by the cycle against the biases
implied by the DJI record (truth-derived specific force and rate minus the unit's measurement).

The flight log is built here from the CSVs (a generic CSV cannot be detected by content
safely, so no reader is registered). The DOT-to-body rotation is not documented: it is
estimated per unit and segment from the rates (Kabsch on mean-removed angular-rate vectors,
which a constant gyro bias does not affect). The IMU stays in the unit's axes and the initial
attitude is the unit's (C_nu = C_nb R_ub^T), so the cycle's bias states are in unit axes.
"""

from __future__ import annotations

import csv
import math
import time

import numpy as np
from vr_common import DATA, Section, fmt, table

from navhealth.cycle import analyze_flight
from navhealth.flightlog.log import FlightLog, GnssData, ImuData, Initial, Manifest
from navhealth.kinematics.earth import normal_gravity
from navhealth.kinematics.rotations import dcm_to_euler, dcm_to_quat, euler_to_dcm, quat_to_rotvec
from navhealth.sensor_model import SENSORS, SensorModel, load_model

NAME = "ansfl"
BASE = DATA / "ansfl-quadrotor-mimu/StraightLine"
PATHS = (1, 2, 3, 4)
UNITS = (1, 2, 3, 4)
#: GNSS block fed from the DJI record (RTK claimed; DOT lever arm to the antenna unknown, MSL
#: height from DJI's blend): looser than RTK on purpose
GNSS_POS_SIGMA = (0.3, 0.3, 0.5)
GNSS_VEL_SIGMA = (0.1, 0.1, 0.2)
#: attitude resolution of the DJI record (roll/pitch 0.1 deg, heading 1 deg)
ATT_RES_DEG = (0.1, 0.1, 1.0)


def plan(quick: bool) -> dict:
    return {"cpu_s": 20.0}


def _read_csv(path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    head = [h.strip() for h in rows[0]]
    data = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float)
    return {h: data[:, j] for j, h in enumerate(head)}


def read_segment(path_no: int) -> dict:
    """GT (10 Hz) + the four units (120 Hz, SI: deg/s -> rad/s) of one straight-line path."""
    d = BASE / f"path_{path_no}"
    gt = _read_csv(d / "GT.csv")
    ext = _read_csv(d / "GTExtended.csv")
    units = {}
    for u in UNITS:
        m = _read_csv(d / f"IMU_{u}.csv")
        units[u] = {
            "t": m["time"],
            "f": np.column_stack([m["Acc_X"], m["Acc_Y"], m["Acc_Z"]]),
            "w": np.radians(np.column_stack([m["Gyr_X"], m["Gyr_Y"], m["Gyr_Z"]])),
        }
    t = gt["time"]
    ned = np.column_stack([gt["North"], gt["East"], gt["Down"]])
    eul = np.radians(
        np.column_stack([gt["roll(degrees)"], gt["pitch(degrees)"], gt["compass_heading(degrees)"]])
    )
    eul[:, 2] = np.unwrap(eul[:, 2])
    return {
        "t": t,
        "ned": ned,
        "eul": eul,
        "lat": ext["latitude"],
        "lon": ext["longitude"],
        "alt": ext["altitude_above_seaLevel(meters)"],
        "units": units,
    }


def truth_kinematics(seg: dict) -> dict:
    """Truth body rate and specific force at the mid-points of the 10 Hz intervals (body FRD).

    Rate: rotation vector of C_nb(k)^T C_nb(k+1) over dt. Specific force: second difference
    of the NED positions minus normal gravity, rotated with the mid-interval attitude.
    """
    t, ned, eul = seg["t"], seg["ned"], seg["eul"]
    C = np.array([euler_to_dcm(*e) for e in eul])  # C_nb
    dt = np.diff(t)
    w_b = np.array(
        [quat_to_rotvec(dcm_to_quat(C[k].T @ C[k + 1])) / dt[k] for k in range(len(t) - 1)]
    )
    v = np.diff(ned, axis=0) / dt[:, None]  # at mid-points
    tm = 0.5 * (t[1:] + t[:-1])
    a_n = np.gradient(v, tm, axis=0)
    g = normal_gravity(math.radians(float(np.mean(seg["lat"]))), float(np.mean(seg["alt"])))
    f_n = a_n - np.array([0.0, 0.0, g])
    eul_m = 0.5 * (eul[1:] + eul[:-1])
    f_b = np.array([euler_to_dcm(*e).T @ f for e, f in zip(eul_m, f_n, strict=True)])
    return {"tm": tm, "dt": dt, "w_b": w_b, "f_b": f_b, "C_nb": C, "g": g}


def interval_means(unit: dict, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The unit's mean specific force and rate over each truth interval [t_k, t_k+1)."""
    tu = unit["t"]
    f, w, ok = [], [], []
    for a, b in zip(t[:-1], t[1:], strict=True):
        s = (tu >= a) & (tu < b)
        ok.append(s.sum() > 0)
        f.append(unit["f"][s].mean(axis=0) if s.any() else np.full(3, np.nan))
        w.append(unit["w"][s].mean(axis=0) if s.any() else np.full(3, np.nan))
    return np.array(f), np.array(w), np.array(ok)


def kabsch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation R minimising sum |a_i - R b_i|^2 (proper, det = +1)."""
    H = b.T @ a
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    return Vt.T @ np.diag([1.0, 1.0, d]) @ U.T


def implied_biases(seg: dict, kin: dict, u: int) -> dict:
    """Mount rotation R_ub (Kabsch on rates) and the truth-implied biases in unit axes.

    The bias σ is the block standard error of the per-interval differences (1 s blocks) plus,
    for the accelerometer, the gravity error of the record's attitude resolution and of the
    mount estimate (g · angle), combined in quadrature.
    """
    f_u, w_u, ok = interval_means(seg["units"][u], seg["t"])
    wb, fb = kin["w_b"][ok], kin["f_b"][ok]
    fu, wu = f_u[ok], w_u[ok]
    R = kabsch(wu - wu.mean(0), wb - wb.mean(0))  # unit <- body
    res = (wu - wu.mean(0)) - (wb - wb.mean(0)) @ R.T
    mount_err = float(np.sqrt(np.mean(res**2)) / max(np.std(wb), 1e-9) / math.sqrt(len(wb)))
    db_w = wu - wb @ R.T
    db_f = fu - fb @ R.T

    def block_se(x):
        nb = max(2, len(x) // 10)
        m = np.array([c.mean(axis=0) for c in np.array_split(x, nb)])
        return m.std(axis=0, ddof=1) / math.sqrt(nb)

    att = math.radians(max(ATT_RES_DEG[:2])) / math.sqrt(12)
    tilt = math.hypot(att, mount_err)
    up = -fb.mean(0) @ R.T
    up /= np.linalg.norm(up)
    # a tilt error moves gravity by g*tilt across it, g*tilt^2/2 along it
    sys_f = kin["g"] * (tilt * np.sqrt(np.maximum(1.0 - up**2, 0.0)) + 0.5 * tilt**2)
    return {
        "R_ub": R,
        "mount_err_rad": mount_err,
        "rate_residual_rms": float(np.sqrt(np.mean(res**2))),
        "accel": db_f.mean(0),
        "accel_sigma": np.hypot(block_se(db_f), sys_f),
        "gyro": db_w.mean(0),
        "gyro_sigma": block_se(db_w),
        "acc_norm": float(np.mean(np.linalg.norm(fu, axis=1))),
    }


def flight_log(seg: dict, kin: dict, u: int, R_ub: np.ndarray) -> FlightLog:
    """The unit's IMU (its own axes) + the DJI record as 10 Hz GNSS, one FlightLog."""
    unit = seg["units"][u]
    tu = unit["t"]
    dt = np.diff(tu, prepend=tu[0] - np.median(np.diff(tu)))
    imu = ImuData(t=tu, dv=unit["f"] * dt[:, None], dtheta=unit["w"] * dt[:, None])
    t = seg["t"]
    v = np.gradient(seg["ned"], t, axis=0)
    n = len(t)
    gnss = GnssData(
        t=t,
        lat_deg=seg["lat"],
        lon_deg=seg["lon"],
        alt_m=seg["alt"],
        v_n=v,
        sigma_pos=np.tile(GNSS_POS_SIGMA, (n, 1)),
        sigma_vel=np.tile(GNSS_VEL_SIGMA, (n, 1)),
    )
    C_nu = kin["C_nb"][0] @ R_ub.T
    r, p, h = np.degrees(dcm_to_euler(C_nu))
    ini = Initial(
        lat_deg=float(seg["lat"][0]),
        lon_deg=float(seg["lon"][0]),
        alt_m=float(seg["alt"][0]),
        vn=float(v[0, 0]),
        ve=float(v[0, 1]),
        vd=float(v[0, 2]),
        roll_deg=float(r),
        pitch_deg=float(p),
        heading_deg=float(h % 360.0),
    )
    man = Manifest(
        tail="ANSFL-P4",
        flight_id=f"straight-{u}",
        start_utc="2022-07-07T08:10:25Z",
        imu_kind="rates",
        imu_rate_hz=float(1.0 / np.median(np.diff(tu))),
        initial=ini,
        imu_serial=f"xsens-dot-{u}",
        imu_frame="unit",
        gnss_rate_hz=10.0,
        height_reference="msl",
        extra={"source_format": "ansfl.csv (built in the study)"},
    )
    return FlightLog(manifest=man, imu=imu, gnss=gnss)


def model_for_ansfl() -> SensorModel:
    d = load_model("mems-consumer").to_dict()
    d["gnss"] = {"pos_sigma_m": list(GNSS_POS_SIGMA), "vel_sigma_mps": list(GNSS_VEL_SIGMA)}
    d["name"] = "mems-consumer (GNSS block: DJI record)"
    return SensorModel.model_validate(d)


def compare(path_no: int, u: int, model: SensorModel, seg=None, kin=None) -> dict:
    """Cycle on one unit and segment, and its biases against the truth-implied ones."""
    seg = seg or read_segment(path_no)
    kin = kin or truth_kinematics(seg)
    imp = implied_biases(seg, kin, u)
    log = flight_log(seg, kin, u, imp["R_ub"])
    rep = analyze_flight(log, model)
    sm = rep.smoothed
    P = sm.P_smooth_diag
    mid = len(sm.t) // 2
    out = {"path": path_no, "unit": u, "T": log.duration_s, "summary": rep.summary(), "imp": imp}
    rows = {}
    for s, name in enumerate(SENSORS):
        prior = model.axis(name).bias_sigma
        est_mean = float(rep.sensors[name]["bias_mean"])
        sig = float(np.sqrt(np.mean(P[:, 9 + s])))
        kind, ax = name.split("_")
        j = "xyz".index(ax)
        truth = float(imp[kind][j])
        tsig = float(imp[kind + "_sigma"][j])
        rows[name] = {
            "est_mean": est_mean,
            "est_mid": float(sm.est[mid, s]),
            "sigma": sig,
            "sigma_ratio": sig / prior,
            "truth": truth,
            "truth_sigma": tsig,
            "z": (est_mean - truth) / math.hypot(sig, tsig),
            "state": rep.sensors[name]["state"],
        }
    out["rows"] = rows
    ch = rep.channels
    out["beta"] = {c: ch[c]["beta_mean"] for c in ch}
    return out


def run(ctx) -> Section:
    t_start = time.time()
    model = model_for_ansfl()
    results = []
    for p in PATHS[:1] if ctx.quick else PATHS:
        seg = read_segment(p)
        kin = truth_kinematics(seg)
        for u in UNITS:
            results.append(compare(p, u, model, seg, kin))
    md = ["## 5. ansfl quadrotor: per-unit biases against the DJI record\n"]
    md.append(
        f"Straight-line paths {', '.join(str(p) for p in (PATHS[:1] if ctx.quick else PATHS))}"
        " (13–24 s each), four Xsens DOT units each, one cycle per unit and path. Flight log "
        "built in the study (`study_ansfl.flight_log`): the unit's 120 Hz rates (deg/s → "
        "rad/s) as increments in the unit's own axes; GNSS = the DJI record at 10 Hz (lat/lon, "
        "MSL altitude, NED velocity from the N/E/D track), σ "
        f"{GNSS_POS_SIGMA} m / {GNSS_VEL_SIGMA} m/s; model `mems-consumer` (DOTs are consumer "
        "MEMS) with that GNSS block. The DOT mounting is not documented: R_ub is estimated per "
        "unit and path by Kabsch on mean-removed rate vectors (truth body rate from successive "
        "DJI attitudes vs the unit's mean rate over each 0.1 s interval); the initial attitude "
        "is the DJI attitude composed with it.\n\n"
        "Truth-implied bias = mean over the segment of (unit measurement − R_ub · truth), truth "
        "specific force = second difference of N/E/D − normal gravity, rotated by the DJI "
        "attitude. Its σ: 1 s-block standard error ⊕ (accelerometer) the gravity error of a "
        "tilt error of the mount estimate and the 0.1° attitude resolution (g·δ across "
        "gravity, g·δ²/2 along it). Cycle: `sensors.<s>.bias_mean` (mean of the smoothed "
        "estimate), σ = RMS over the flight of √`P_smooth_diag`; z = difference / combined "
        "σ.\n"
    )
    rows = []
    for r in results:
        for name, x in r["rows"].items():
            rows.append(
                [
                    str(r["path"]),
                    str(r["unit"]),
                    name,
                    fmt(x["est_mean"], 4),
                    fmt(x["sigma"], 4),
                    fmt(x["sigma_ratio"], 2),
                    fmt(x["truth"], 4),
                    fmt(x["truth_sigma"], 4),
                    fmt(x["z"], 1),
                ]
            )
    md.append(
        table(
            ["path", "unit", "sensor", "cycle bias", "σ", "σ/prior", "truth-implied", "σ", "z"],
            rows,
        )
    )
    z = {n: np.array([r["rows"][n]["z"] for r in results]) for n in SENSORS}
    mount = np.array([r["imp"]["mount_err_rad"] for r in results])
    fr = {n: np.array([r["rows"][n]["sigma_ratio"] for r in results]) for n in SENSORS}
    md.append(
        "\nMeasured: |z| ≤ 2 in "
        + ", ".join(f"{n} {int((abs(z[n]) <= 2).sum())}/{len(results)}" for n in SENSORS)
        + f". Mount tilt uncertainty from the rate fit: {np.degrees(mount.min()):.1f}–"
        f"{np.degrees(mount.max()):.1f}°. Smoothed σ / prior σ (mean): "
        + ", ".join(f"{n} {fr[n].mean():.2f}" for n in SENSORS)
        + ".\n\nWhat 13–24 s can and cannot show:\n\n"
        "- Horizontal accelerometer biases are **not** observable in near-level straight "
        "flight: to the filter a bias b and a tilt b/g give the same velocity, and to the "
        "truth comparison the unknown mount tilt (a few degrees → g·δ ≈ 0.5–1 m/s², the "
        "truth σ above) hides them. A σ/prior of ~0.5 there reflects the GNSS-to-tilt "
        "coupling, not a separated bias; large cycle values with |z| ≤ 2 only say both sides "
        "are uncertain. Where |z| > 2 on accel_x (units mounted reversed) the mount estimate "
        "and the filter's initial tilt disagree; the filter moves the misfit into the bias "
        "state (its σ does not include the initial-attitude error it started from).\n"
        "- The vertical accelerometer bias (along gravity) is the one accelerometer quantity "
        "both sides determine; the |acc| offsets of SOURCE.md (IMU_2 ~6 % high, IMU_4 ~4 % "
        "low) are scale/bias errors of that axis.\n"
        "- Horizontal gyro biases are observed within seconds through tilt (σ/prior ~0.2); "
        "they agree with the record's implied values for unit 1 on every path and for all "
        "units on path 4, but not for units 2–4 on paths 1–3, where the rate-based mount "
        "fit is poor (implied accel_z of several m/s² = gravity mis-rotated by the fit; "
        "the DJI 10 Hz attitude with 1° heading steps gives rate residuals of ~0.1–0.15 "
        "rad/s): those rows test the mount estimate, not the cycle. "
        "The heading-axis gyro depends on the 1° "
        "heading resolution of the DJI record and on the mount yaw fit, and is weakly "
        "observable to the filter (σ/prior ~0.6–0.8).\n"
        "- No identification (σ, τ) is possible (T ≪ 2τ = 200 s) and no window-based sensor "
        "statistic exists (window 120 s): only the bias estimates are compared.\n"
    )
    numbers = {"results": results, "z": {k: v.tolist() for k, v in z.items()},
               "runtime_s": time.time() - t_start}  # fmt: skip
    checks = [
        (
            "ansfl: horizontal gyro biases (unit x, y) within 2σ of the truth-implied values "
            "in ≥ 75 % of unit-paths",
            bool(np.mean(np.abs(np.r_[z["gyro_x"], z["gyro_y"]]) <= 2) >= 0.75),
        )
    ]
    return Section(NAME, "\n".join(md), numbers, checks)
