"""Benchmark: read and write a one-hour v1 flight log (100 Hz IMU, 10 Hz GNSS).

Run ``python tests/benchmarks/bench_flightlog.py``. Prints measured times against the
targets and against a csv-module baseline (csv.reader + float per cell, and csv.writer with
repr) measured in the same run on the same member text.
"""

from __future__ import annotations

import csv
import io
import sys
import time
import zipfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "flightlog"))

from factories import make_log  # noqa: E402

from navhealth.flightlog import read_flightlog, write_flightlog  # noqa: E402
from navhealth.flightlog.writer import members  # noqa: E402

READ_TARGET_S = 1.0
WRITE_TARGET_S = 5.0


def _best(fn, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _csv_read(blobs: dict[str, bytes]) -> None:
    for name in ("imu.csv", "gnss.csv"):
        rows = csv.reader(io.StringIO(blobs[name].decode()))
        next(rows)
        np.array([[float(c) for c in r] for r in rows])


def _csv_write(log) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerows(np.column_stack([log.imu.t, log.imu.dv, log.imu.dtheta]).tolist())
    w.writerows(
        np.column_stack(
            [log.gnss.t, log.gnss.lat_deg, log.gnss.lon_deg, log.gnss.alt_m, log.gnss.v_n]
        ).tolist()
    )


def main() -> None:
    log = make_log(duration_s=3600.0, seed=7)
    buf = io.BytesIO()
    t_write = _best(lambda: write_flightlog(io.BytesIO(), log), repeat=2)
    write_flightlog(buf, log)
    data = buf.getvalue()
    blobs = members(log)
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        t_unzip = _best(lambda: [zf.read(n) for n in zf.namelist()], repeat=2)
    t_read = _best(lambda: read_flightlog(data))
    back = read_flightlog(data)
    assert np.array_equal(back.imu.dv, log.imu.dv) and np.array_equal(back.gnss.t, log.gnss.t)
    t_csv_read = _best(lambda: _csv_read(blobs), repeat=1)
    t_csv_write = _best(lambda: _csv_write(log), repeat=1)
    t_parse = t_read - t_unzip
    imu_mb = len(blobs["imu.csv"]) / 1e6
    print(
        f"one-hour log: {log.imu.t.size} IMU rows ({imu_mb:.1f} MB text), "
        f"{log.gnss.t.size} GNSS rows, archive {len(data) / 1e6:.1f} MB"
    )
    print(f"{'step':<34}{'measured s':>12}{'target s':>10}{'csv-module s':>14}{'speed-up':>10}")
    rows = [
        ("read_flightlog (unzip+parse+check)", t_read, READ_TARGET_S, t_csv_read + t_unzip),
        ("  of which parse+check", t_parse, READ_TARGET_S, t_csv_read),
        ("  of which unzip (zipfile)", t_unzip, None, None),
        ("write_flightlog (format+deflate)", t_write, WRITE_TARGET_S, None),
        ("  of which CSV formatting", _best(lambda: members(log), 1), None, t_csv_write),
    ]
    for name, val, target, base in rows:
        tgt = f"{target:.2f}" if target else "-"
        b = f"{base:.2f}" if base else "-"
        ratio = f"{base / val:.1f}x" if base else "-"
        print(f"{name:<34}{val:>12.3f}{tgt:>10}{b:>14}{ratio:>10}")


if __name__ == "__main__":
    main()
