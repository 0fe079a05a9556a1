"""Simulator speed: a 1 h flight at 100 Hz generated and written in < 3 s.

Rows: trajectory (``reference_flight``), sensor errors + GNSS/baro (``simulate_flight`` on a
given trajectory), write (``write_flightlog``), and the total against the 3 s target. The
baseline, measured in the same run, is a naive Python-loop Gauss-Markov generator timed on a
slice and scaled to the six axes x 360 001 samples that the vectorised generator produces.
A second baseline times the previous writer's method on the same log: CPython ``repr`` of the
nested lists for the CSV text, then a one-shot deflate per member (level 1).
"""

from __future__ import annotations

import io
import math
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

from navhealth.flightlog import write_flightlog
from navhealth.flightlog.writer import _tables
from navhealth.simulation import gauss_markov, reference_flight, simulate_flight

TARGET_S = 3.0
DURATION_S = 3600.0
IMU_HZ = 100.0


def _naive_gm(n: int, dt: float, sigma: float, tau: float, rng: np.random.Generator) -> list[float]:
    phi = math.exp(-dt / tau)
    q = sigma * math.sqrt(1.0 - phi * phi)
    x = sigma * rng.standard_normal()
    out = [x]
    for _ in range(n - 1):
        x = phi * x + q * rng.standard_normal()
        out.append(x)
    return out


def _repr_write(log) -> None:
    """The previous writer: repr-formatted CSV text, then ``writestr`` (deflate level 1)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, v in _tables(log).items():
            if isinstance(v, bytes):
                blob = v
            else:
                names, matrix = v
                body = repr(matrix.tolist())[2:-2].replace("], [", "\n").replace(", ", ",")
                blob = (",".join(names) + "\n" + body + "\n").encode("ascii")
            zf.writestr(zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0)), blob)


def main() -> None:
    n = int(DURATION_S * IMU_HZ) + 1
    t0 = time.perf_counter()
    traj = reference_flight(DURATION_S, imu_hz=IMU_HZ, seed=0)
    t1 = time.perf_counter()
    log = simulate_flight(traj, seed=0, with_truth=False)
    t2 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "sim.zip"
        write_flightlog(out, log)
        t3 = time.perf_counter()
        size_mb = out.stat().st_size / 1e6
    total = t3 - t0

    r0 = time.perf_counter()
    _repr_write(log)
    t_repr = time.perf_counter() - r0

    # vectorised GM alone vs the naive loop (slice of 50 000 samples, scaled)
    rng = np.random.default_rng(1)
    g0 = time.perf_counter()
    for _ in range(6):
        gauss_markov(n, 1.0 / IMU_HZ, 1e-3, 300.0, rng)
    g1 = time.perf_counter()
    slice_n = 50_000
    b0 = time.perf_counter()
    _naive_gm(slice_n, 1.0 / IMU_HZ, 1e-3, 300.0, rng)
    naive = (time.perf_counter() - b0) * 6 * n / slice_n

    print(
        f"1 h flight at {IMU_HZ:g} Hz: {n} IMU rows, {log.gnss.t.size} GNSS rows, {size_mb:.1f} MB"
    )
    print(f"{'stage':<34}{'measured s':>12}{'target s':>10}{'ratio':>10}")
    print(f"{'reference_flight':<34}{t1 - t0:>12.3f}{'':>10}{'':>10}")
    print(f"{'simulate_flight (errors, aiding)':<34}{t2 - t1:>12.3f}{'':>10}{'':>10}")
    print(f"{'write_flightlog':<34}{t3 - t2:>12.3f}{'':>10}{'':>10}")
    print(
        f"{'  write, repr text (old, baseline)':<34}{t_repr:>12.3f}{'':>10}"
        f"{(t3 - t2) / t_repr:>10.3f}"
    )
    print(f"{'total generate + write':<34}{total:>12.3f}{TARGET_S:>10.1f}{total / TARGET_S:>10.2f}")
    print(f"{'GM 6 axes, lfilter':<34}{g1 - g0:>12.3f}{'':>10}{'':>10}")
    print(
        f"{'GM 6 axes, naive loop (baseline)':<34}{naive:>12.3f}{'':>10}{(g1 - g0) / naive:>10.3f}"
    )
    print(f"target met: {total < TARGET_S}")


if __name__ == "__main__":
    main()
