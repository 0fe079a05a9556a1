"""Unit-mismatch evidence on simulated and real logs, as logged and rescaled (docs/reliability.md).

For each log: as read, with the accelerometer divided by g0 (a log in g) and with the gyro
times 180/pi (a log in deg/s), prints median |f|, the gyro-to-track slope k, its correlation,
degrees of turning, median |omega| and the outcome (ok / warn / REFUSED).
Run from the worktree root: ``PYTHONPATH=backend python tests/reliability/measure_units.py``
(the real logs are read from ../shared/data next to the main checkout when present).
"""

import sys
from pathlib import Path

import numpy as np

from navhealth.flightlog import FlightLogError, read_any
from navhealth.flightlog.units import check_units
from navhealth.simulation import simulate_flight

DATA = Path("/work/shared/data") if len(sys.argv) < 2 else Path(sys.argv[1])
REAL = [
    "ardupilot-erlerobot-logs/pxf/plane/5-12-2014/05_12_2014_E.BIN",
    "ardupilot-erlerobot-logs/pxf/plane/4-12-2014/329.BIN",
    *(
        f"ardupilot-erlerobot-logs/pxf/copter/{p}"
        for p in (
            "14-11-2014/118.BIN", "5-12-2014/218.BIN", "26-11-2014/181.BIN", "15-12-2014/16.BIN",
            "10-11-2014/103.BIN", "10-11-2014/104.BIN", "10-11-2014/105.BIN", "17-11-2014/119.BIN",
            "6-11-2014/GPS_issues1.BIN", "6-11-2014/GPS_issues2.BIN", "6-11-2014/GPS_issues3.BIN",
        )
    ),
    "px4-ulog-rs/tests/fixtures/esc_status_log.ulg",
]  # fmt: skip


def row(name: str, log) -> None:
    i, g, m = log.imu, log.gnss, log.manifest
    args = dict(rate_hz=m.imu_rate_hz, lat_deg=m.initial.lat_deg, alt_m=m.initial.alt_m)
    for label, dv, dth in (
        ("as logged", i.dv, i.dtheta),
        ("accel in g", i.dv / 9.80665, i.dtheta),
        ("gyro in deg/s", i.dv, np.degrees(i.dtheta)),
    ):
        e = check_units(i.t, dv, dth, g.t, g.v_n, **args)
        out = "REFUSED" if e.errors else ("warn" if e.warnings else "ok")
        what = ", ".join(x.split(":")[0] for x in e.errors + e.warnings)
        print(
            f"| {name} | {label} | {e.median_force:.3g} | {e.gyro_slope:.3g} | "
            f"{e.gyro_correlation:.2f} | {np.degrees(e.turning_rad):.0f} | {e.median_rate:.3g} | "
            f"{out}{f' ({what})' if what else ''} |"
        )


print(
    "| log | as | median abs f [m/s^2] | k | rho | turns [deg] | median abs w [rad/s] | outcome |"
)
print("|---|---|---|---|---|---|---|---|")
for seed in (1, 2, 3):
    row(f"simulated 600 s, seed {seed}", simulate_flight(duration_s=600.0, seed=seed))
for rel in REAL:
    path = DATA / rel
    if not path.is_file():
        print(f"| {rel} | (absent) | | | | | | |")
        continue
    try:
        row(rel.split("/", 1)[1], read_any(path))
    except FlightLogError as exc:
        print(f"| {rel} | not readable: {exc.problems[0].message[:60]} | | | | | | |")
