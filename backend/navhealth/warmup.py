"""Build numba's on-disk caches ahead of the first real run (``python -m navhealth.warmup``).

Every kernel is compiled with ``cache=True``; the first call of each compiles it (about 20 s
for the whole cycle on one core) and later processes load the result. ``make install`` runs
this once, so a fresh install's first ``navhealth analyze`` (or first service job) loads
caches instead of compiling. A short simulated flight written and read back as format v1,
analysed with the default model and with the scale-factor states, reaches every cached
kernel of the reader, the writer, the simulator and the cycle.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path


def warm_up(duration_s: float = 600.0) -> float:
    """Run the cycle once on a short simulated flight; returns the seconds it took.

    Parameters
    ----------
    duration_s : float
        Length of the simulated flight (the simulator's shortest); kernels compile whatever its
        length.
    """
    from navhealth.cycle import CycleOptions, analyze_flight
    from navhealth.estimation import FilterOptions
    from navhealth.flightlog import read_any, write_flightlog
    from navhealth.sensor_model import default_model
    from navhealth.simulation import simulate_flight

    t0 = time.perf_counter()
    log = simulate_flight(duration_s=duration_s, seed=1)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "warmup.zip"
        write_flightlog(path, log)
        log = read_any(path)
    model = default_model()
    analyze_flight(log, model).to_json()
    analyze_flight(log, model, CycleOptions(filter=FilterOptions(scale_factors=True))).to_json()
    return time.perf_counter() - t0


def main() -> int:
    """Entry point of ``python -m navhealth.warmup``."""
    print("navhealth: building numba caches (one short simulated flight)...", file=sys.stderr)
    took = warm_up()
    print(f"navhealth: numba caches ready ({took:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
