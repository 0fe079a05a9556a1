"""Estimation speed and memory (issue 3): forward + record + smooth on a 1 h flight.

Rows
----
* forward (``run_forward``: mechanization at 100 Hz, U-D filter at 10 Hz, record) and smooth
  (``smooth``) on a simulated 1 h flight, 15 states and 21 (``scale_factors=True``), best of 2,
  one core (the kernels are single-threaded), against the 1 s target for 15 states.
* Baseline, measured in the same run on the same data: a straightforward filterpy/numpy
  implementation of the same error-state model. Per epoch Phi, G, q come from the record's
  linearisation (``ins_model.transition_matrix``), H rows from ``_ins_kernels.build_h``, and
  the measurement is the record's innovation (``z = nu + h x``, so the baseline sees the same
  data); filterpy ``KalmanFilter.predict``/``update`` (Joseph form) per scalar channel with
  ``r_eff``, the closed-loop reset x = 0 after each epoch, then a numpy RTS pass for the
  closed loop (``d_i = C_i (d_{i+1} + x_{i+1|i+1})``, ``C_i = P_i|i Phi' P_{i+1|i}^-1``) with
  smoothed covariances. It is timed on the first ``SLICE_S`` seconds of the flight and scaled
  linearly to the whole flight; it does *not* include the 100 Hz mechanization, which the fast
  path does, so the ratio is conservative. Its filtered and smoothed states are compared with
  the fast path's on the same slice (printed as max differences).
* Memory: per case a fresh subprocess loads the log (the first h hours of one 10 h flight,
  simulated in another subprocess and pickled, so the simulator's own peak is not counted)
  and runs forward + smooth; peak RSS (``VmHWM``) is printed with the interpreter+imports
  RSS and the log's own arrays, plus ``ForwardRecord.nbytes`` per flight-hour. Growth:
  0.5, 1, 2, 4, 8 h at 15 states; the 10 h / 10 Hz GNSS / 21-state case against the 1 GB
  requirement.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TARGET_15_S = 1.0
TARGET_RATIO = 20.0
SLICE_S = 300.0
GROWTH_H = (0.5, 1.0, 2.0, 4.0, 8.0)
LONG_H = 10.0
LIMIT_GB = 1.0
SEED = 0


# ---------------------------------------------------------------------------------------------
# subprocess entry points
# ---------------------------------------------------------------------------------------------
def _head(log, seconds: float):
    """The first ``seconds`` of a flight log (every time-indexed array cut at t0 + seconds)."""
    t0 = log.imu.t[0]
    parts = {}
    for name in ("imu", "gnss", "air", "truth"):
        part = getattr(log, name)
        if part is None:
            continue
        keep = part.t <= t0 + seconds
        cut = {
            f.name: getattr(part, f.name)[keep]
            for f in dataclasses.fields(part)
            if isinstance(getattr(part, f.name), np.ndarray)
            and getattr(part, f.name).shape[:1] == part.t.shape
        }
        parts[name] = dataclasses.replace(part, **cut)
    return dataclasses.replace(log, **parts)


def _simulate_to(hours: list[float], folder: str) -> None:
    """Simulate the longest flight once; pickle its first h hours for every h."""
    from navhealth.simulation import simulate_flight

    log = simulate_flight(duration_s=max(hours) * 3600.0, seed=SEED)
    for h in hours:
        with open(Path(folder) / f"log_{h:g}h.pkl", "wb") as fh:
            pickle.dump(_head(log, h * 3600.0), fh, protocol=pickle.HIGHEST_PROTOCOL)


def _log_nbytes(log) -> int:
    total = 0
    for part in (log.imu, log.gnss, log.air, log.truth):
        if part is None:
            continue
        for f in dataclasses.fields(part):
            v = getattr(part, f.name)
            if isinstance(v, np.ndarray):
                total += v.nbytes
    return total


def _measure(path: str, scale_factors: bool) -> None:
    from navhealth.estimation import FilterOptions, run_forward, smooth
    from navhealth.sensor_model import default_model

    model = default_model()
    options = FilterOptions(scale_factors=scale_factors)
    rss_imports = _hwm()
    with open(path, "rb") as fh:
        log = pickle.load(fh)
    rss_loaded = _rss_now()
    # load the numba caches on the first 2 min so the timings below exclude it (their memory
    # is counted in the peak)
    smooth(run_forward(_head(log, 120.0), model, options))
    t0 = time.perf_counter()
    rec = run_forward(log, model, options)
    t1 = time.perf_counter()
    sm = smooth(rec)
    t2 = time.perf_counter()
    peak = _hwm()
    sm_bytes = sum(v.nbytes for v in vars(sm).values() if isinstance(v, np.ndarray))
    sm_bytes += sum(v.nbytes for v in sm.blocks.values())
    out = {
        "n": rec.layout.n,
        "hours": log.duration_s / 3600.0,
        "forward_s": t1 - t0,
        "smooth_s": t2 - t1,
        "peak_rss": peak,
        "rss_imports": rss_imports,
        "rss_loaded": rss_loaded,
        "log_bytes": _log_nbytes(log),
        "record_bytes": rec.nbytes,
        "smoothed_bytes": sm_bytes,
    }
    print(json.dumps(out))


def _hwm() -> int:
    """Peak RSS of this process in bytes (VmHWM: reset at exec, unlike ``ru_maxrss``, which
    a subprocess inherits from its parent)."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def _rss_now() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _sub(*args: str) -> str:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    res = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), *args],
        check=True,
        capture_output=True,
        text=True,
        env=env,
    )
    return res.stdout


# ---------------------------------------------------------------------------------------------
# baseline: filterpy / numpy
# ---------------------------------------------------------------------------------------------
def _baseline(rec, n_epochs: int):
    """filterpy forward + numpy closed-loop RTS over the first ``n_epochs`` of ``rec``."""
    from filterpy.kalman import KalmanFilter

    from navhealth.estimation import _ins_kernels as K
    from navhealth.estimation.ins_model import transition_matrix

    n = rec.layout.n
    m = rec.nu.shape[1]
    U0, d0 = rec.ckpt_U[0], rec.ckpt_d[0]
    kf = KalmanFilter(dim_x=n, dim_z=1)
    kf.x = np.zeros((n, 1))
    kf.P = U0 @ np.diag(d0) @ U0.T
    h = np.zeros(n)
    s_a = rec.s_a  # dense (E, 7), built on access
    x_post = np.zeros((n_epochs, n))
    P_post = np.zeros((n_epochs, n, n))
    P_prior = np.zeros((n_epochs, n, n))
    Phis = np.zeros((n_epochs, n, n))
    t0 = time.perf_counter()
    for i in range(n_epochs):
        if i > 0:
            _, Phi, G, q = transition_matrix(rec.lin[i], rec.layout, (rec.ci, rec.cf))
            kf.F = Phi
            kf.Q = G @ np.diag(q) @ G.T
            kf.predict()
            Phis[i] = Phi
        P_prior[i] = kf.P
        for j in range(m):
            if rec.used[i, j] != 1:
                continue
            K.build_h(j, rec.lever_n[i], rec.ci, h)
            if s_a[i, j] != 1.0:
                kf.P = kf.P * s_a[i, j]
            z = rec.nu[i, j] + h @ kf.x[:, 0]
            kf.update(np.array([[z]]), R=rec.r_eff[i, j], H=h[None, :].copy())
        x_post[i] = kf.x[:, 0]
        P_post[i] = kf.P
        kf.x = np.zeros((n, 1))  # closed loop: the estimate went into the navigation solution
    t1 = time.perf_counter()
    d = np.zeros((n_epochs, n))
    P_s = P_post.copy()
    for i in range(n_epochs - 2, -1, -1):
        C = np.linalg.solve(P_prior[i + 1], Phis[i + 1] @ P_post[i]).T
        d[i] = C @ (d[i + 1] + x_post[i + 1])
        P_s[i] = P_post[i] + C @ (P_s[i + 1] - P_prior[i + 1]) @ C.T
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, x_post, d, P_s


def _truncate(rec, n_epochs: int):
    """The record of the first ``n_epochs`` epochs (as if the flight had ended there)."""
    per_epoch = {
        f.name: getattr(rec, f.name)[:n_epochs]
        for f in dataclasses.fields(rec)
        if isinstance(getattr(rec, f.name), np.ndarray)
        and getattr(rec, f.name).shape[:1] == (rec.n_epochs,)
        and f.name not in ("ci", "cf", "sa_at", "sa_val")
    }
    c = math.ceil(n_epochs / rec.options.checkpoint)
    keep = rec.sa_at < n_epochs * len(rec.channels)  # the inflations, by flat index i * 7 + j
    return dataclasses.replace(
        rec, ckpt_U=rec.ckpt_U[:c], ckpt_d=rec.ckpt_d[:c], sa_at=rec.sa_at[keep],
        sa_val=rec.sa_val[keep], **per_epoch,
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
def _best_fast(log, model, options, repeat: int = 2):
    from navhealth.estimation import run_forward, smooth

    best = (math.inf, math.inf)
    rec = sm = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        rec = run_forward(log, model, options)
        t1 = time.perf_counter()
        sm = smooth(rec)
        t2 = time.perf_counter()
        if (t2 - t0) < sum(best):
            best = (t1 - t0, t2 - t1)
    return rec, sm, best


def _speed() -> None:
    from navhealth.estimation import FilterOptions, run_forward, smooth
    from navhealth.sensor_model import default_model
    from navhealth.simulation import simulate_flight

    model = default_model()
    warm = simulate_flight(duration_s=600.0, seed=1)
    for sf in (False, True):  # numba cache load / compile outside the timing
        smooth(run_forward(warm, model, FilterOptions(scale_factors=sf)))
    log = simulate_flight(duration_s=3600.0, seed=SEED)
    print(
        f"1 h flight (seed {SEED}): {log.imu.t.size} IMU samples at 100 Hz, "
        f"{log.gnss.t.size} GNSS fixes at 10 Hz; baseline timed on the first {SLICE_S:g} s "
        "and scaled to the flight"
    )
    head = (
        f"{'case':<28}{'forward s':>10}{'smooth s':>10}{'total s':>9}{'target':>8}"
        f"{'baseline s':>12}{'speed-up':>10}{'target':>8}"
    )
    print(head)
    checks = []
    for sf in (False, True):
        rec, sm, (tf, ts) = _best_fast(log, model, FilterOptions(scale_factors=sf))
        n_slice = int(round(SLICE_S / rec.options.filter_dt)) + 1
        bf, bs, bx, bd, bP = _baseline(rec, n_slice)
        scale = rec.n_epochs / n_slice
        base = (bf + bs) * scale
        total = tf + ts
        tgt = f"{TARGET_15_S:.1f}" if not sf else "-"
        print(
            f"{f'{rec.layout.n} states (fast path)':<28}{tf:>10.3f}{ts:>10.3f}{total:>9.3f}"
            f"{tgt:>8}{base:>12.2f}{base / total:>9.1f}x{f'{TARGET_RATIO:.0f}x':>8}"
        )
        print(
            f"{'  baseline fwd / RTS (scaled)':<28}{bf * scale:>10.2f}{bs * scale:>10.2f}"
            f"{base:>9.2f}{'':>8}{'':>12}{'':>10}"
        )
        # the baseline computes the same thing: compare on the slice
        part = smooth(_truncate(rec, n_slice))
        dx = np.max(np.abs(bx - rec.x[:n_slice]))
        sign = 1.0 if np.abs(bd - part.d).max() <= np.abs(bd + part.d).max() else -1.0
        dd = np.max(np.abs(bd - sign * part.d))
        dP = np.max(np.abs(np.einsum("eii->ei", bP) - part.P_smooth_diag) / part.P_smooth_diag)
        checks.append(
            (rec.layout.n, sign, dx, np.abs(rec.x[:n_slice]).max(), dd, np.abs(bd).max(), dP)
        )
        if not sf:
            nb15 = rec.nbytes
            rec15, ts15 = rec, ts
        else:
            nb21 = rec.nbytes
    # the cycle also samples the sensor biases' smoothing-error lag covariance (identification)
    t_lag = math.inf
    for _ in range(2):
        t0 = time.perf_counter()
        smooth(rec15, error_lag_states=range(9, 15))
        t_lag = min(t_lag, time.perf_counter() - t0)
    print(
        f"smooth with the error lag covariance of the 6 sensor biases (the cycle's call): "
        f"{t_lag:.3f} s vs {ts15:.3f} s plain in this run ({t_lag / ts15:.2f}x)"
    )
    for n, sign, dx, xm, dd, dm, dP in checks:
        print(
            f"check {n} states, baseline vs fast on the slice: max|dx_filt| {dx:.1e} "
            f"(max|x| {xm:.1e}), max|d_RTS - ({sign:+.0f}) d| {dd:.1e} (max|d| {dm:.1e}), "
            f"max rel diff diag P_smooth {dP:.1e}"
        )
    print(
        f"record size: {nb15 / 1e6:.1f} MB per flight-hour (15 states), "
        f"{nb21 / 1e6:.1f} MB (21 states)"
    )


def _memory() -> None:
    print(
        f"\nGrowth with flight length (15 states; each case a fresh subprocess loading the "
        f"first h hours of one {LONG_H:g} h flight simulated and pickled by another subprocess)"
    )
    print(
        f"{'hours':>6}{'forward s':>11}{'smooth s':>10}{'s / h':>8}{'peak RSS MB':>13}"
        f"{'imports MB':>12}{'log MB':>9}{'record MB':>11}{'smoothed MB':>13}{'MB / h':>9}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        _sub("--simulate", tmp, *(f"{h:g}" for h in GROWTH_H + (LONG_H,)))
        for hours in GROWTH_H + (LONG_H,):
            path = str(Path(tmp) / f"log_{hours:g}h.pkl")
            cases = [False] if hours != LONG_H else [True]
            if hours == 1.0:
                cases = [False, True]
            for sf in cases:
                r = json.loads(_sub("--measure", path, "1" if sf else "0").strip().splitlines()[-1])
                if hours == LONG_H:
                    long_case = r
                    continue
                tot = r["forward_s"] + r["smooth_s"]
                grow = (r["peak_rss"] - r["rss_imports"]) / 1e6 / r["hours"]
                label = f"{r['hours']:g}" + ("*" if sf else "")
                print(
                    f"{label:>6}{r['forward_s']:>11.2f}{r['smooth_s']:>10.2f}"
                    f"{tot / r['hours']:>8.2f}{r['peak_rss'] / 1e6:>13.0f}"
                    f"{r['rss_imports'] / 1e6:>12.0f}{r['log_bytes'] / 1e6:>9.0f}"
                    f"{r['record_bytes'] / 1e6:>11.0f}{r['smoothed_bytes'] / 1e6:>13.0f}"
                    f"{grow:>9.0f}"
                )
            Path(path).unlink()
    print("(* = 21 states; MB / h = (peak RSS - imports RSS) / flight hours)")
    r = long_case
    peak_gb = r["peak_rss"] / 1e9
    print(
        f"\n{LONG_H:g} h flight, 10 Hz GNSS, {r['n']} states (scale_factors=True): "
        f"forward {r['forward_s']:.1f} s + smooth {r['smooth_s']:.1f} s"
    )
    print(f"{'quantity':<46}{'measured GB':>12}{'limit GB':>10}{'ratio':>8}")
    print(f"{'peak RSS forward + smooth (whole process)':<46}{peak_gb:>12.3f}{LIMIT_GB:>10.1f}"
          f"{peak_gb / LIMIT_GB:>8.2f}")  # fmt: skip
    for name, key in (
        ("  interpreter + imports + numba", "rss_imports"),
        ("  the input log's arrays", "log_bytes"),
        ("  forward record", "record_bytes"),
        ("  smoothed flight", "smoothed_bytes"),
    ):
        print(f"{name:<46}{r[key] / 1e9:>12.3f}")
    print(f"requirement met (peak <= {LIMIT_GB:g} GB): {peak_gb <= LIMIT_GB}")


def main() -> None:
    _speed()
    _memory()


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--simulate":
        _simulate_to([float(h) for h in sys.argv[3:]], sys.argv[2])
    elif len(sys.argv) > 1 and sys.argv[1] == "--measure":
        _measure(sys.argv[2], sys.argv[3] == "1")
    else:
        main()
