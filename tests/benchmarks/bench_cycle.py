"""Speed of the complete unified cycle (issue 4) on a simulated 1 h flight.

Rows
----
* ``analyze_flight(log, default_model())`` in-process, best of 2 after a warm-up on a 10 min
  flight (numba caches loaded), one core; stage times from its ``progress`` callback
  (forward, smoothing, diagnosis, identification), against the 2 s target. ``to_json`` (the
  report document) is timed separately.
* ``navhealth analyze LOG --json OUT`` end to end as a subprocess (interpreter start, imports,
  reading and checking the v1 archive written by ``write_flightlog``, the cycle, writing the
  JSON), numba cache warm, best of 2.
* Baselines measured in the same run: ``run_forward`` alone (the cycle's first step), and
  ``read_flightlog`` alone in-process and ``navhealth validate LOG`` (start-up + reading) as a
  subprocess.
* Issue 17 item 8, the cost of ``analyze`` beyond its cycle: the end-to-end subprocess minus
  the in-process ``analyze_flight`` (target <= 1.2 s); reading the 1 h log as analysis does
  (``read_any(path, truth=False)``, target <= 0.5 s) and with its truth.csv; ``--plots`` on
  top of the same run (target <= 3 s); and how many numba cache files the first CLI run of
  this bench wrote (0 when ``make install``'s warm-up built them: no compile on first run).
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_CYCLE_S = 2.0
TARGET_OUTSIDE_S = 1.2  # analyze end to end minus analyze_flight
TARGET_READ_S = 0.5  # reading a 1 h v1 log as analysis does
TARGET_PLOTS_S = 3.0  # --plots on top of analyze
BACKEND = Path(__file__).resolve().parents[2] / "backend"
SEED = 0


def _cli() -> list[str]:
    exe = Path(sys.executable).parent / "navhealth"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("navhealth")
    return [found] if found else [sys.executable, "-m", "navhealth.cli"]


def _cache_files() -> set[Path]:
    return set(BACKEND.rglob("*.nbi")) | set(BACKEND.rglob("*.nbc"))


def _best_sub(cmd: list[str], repeat: int = 2) -> float:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, env=env)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    from navhealth.cycle import analyze_flight
    from navhealth.estimation import run_forward
    from navhealth.flightlog import read_any, read_flightlog, write_flightlog
    from navhealth.sensor_model import default_model
    from navhealth.simulation import simulate_flight

    model = default_model()
    analyze_flight(simulate_flight(duration_s=600.0, seed=1), model).to_json()  # warm-up
    log = simulate_flight(duration_s=3600.0, seed=SEED)

    best = math.inf
    stages: dict[str, float] = {}
    for _ in range(2):
        marks: list[tuple[str, float]] = []
        t0 = time.perf_counter()
        report = analyze_flight(
            log,
            model,
            progress=lambda stage, _f, marks=marks: marks.append((stage, time.perf_counter())),
        )
        total = time.perf_counter() - t0
        if total < best:
            best = total
            # stage k runs from its callback to the next one
            stages = {stage: marks[k + 1][1] - t for k, (stage, t) in enumerate(marks[:-1])}
            stages["(outside the callbacks)"] = total - (marks[-1][1] - marks[0][1])
    t0 = time.perf_counter()
    report.to_json()
    t_json = time.perf_counter() - t0
    fwd = math.inf
    for _ in range(2):
        t0 = time.perf_counter()
        run_forward(log, model, report.options.filter)
        fwd = min(fwd, time.perf_counter() - t0)

    cli = _cli()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "flight.zip"
        write_flightlog(path, log)
        size_mb = path.stat().st_size / 1e6
        t_read = math.inf
        for _ in range(2):
            t0 = time.perf_counter()
            read_flightlog(path)
            t_read = min(t_read, time.perf_counter() - t0)
        t_read_an = math.inf
        for _ in range(2):
            t0 = time.perf_counter()
            read_any(path, truth=False)
            t_read_an = min(t_read_an, time.perf_counter() - t0)
        out = Path(tmp) / "report.json"
        before = _cache_files()
        t_first = _best_sub([*cli, "analyze", str(path), "--json", str(out)], repeat=1)
        compiled = len(_cache_files() - before)
        t_cli = min(t_first, _best_sub([*cli, "analyze", str(path), "--json", str(out)]))
        t_plots = _best_sub(
            [*cli, "analyze", str(path), "--json", str(out), "--plots", str(Path(tmp) / "p")]
        )
        json_kb = out.stat().st_size / 1e3
        t_validate = _best_sub([*cli, "validate", str(path)])
        t_start = _best_sub([sys.executable, "-c", "import navhealth.cli, navhealth.cycle"])

    print(
        f"1 h flight (seed {SEED}): {log.imu.t.size} IMU samples, {log.gnss.t.size} GNSS fixes, "
        f"archive {size_mb:.1f} MB; model default_model()"
    )
    print(f"{'step':<46}{'measured s':>11}{'target s':>10}{'vs forward':>12}")
    print(
        f"{'analyze_flight (whole cycle, in-process)':<46}{best:>11.3f}"
        f"{TARGET_CYCLE_S:>10.1f}{best / fwd:>11.2f}x"
    )
    for name, t in stages.items():
        print(f"{'  ' + name:<46}{t:>11.3f}{'':>10}{t / fwd:>11.2f}x")
    print(f"{'report.to_json()':<46}{t_json:>11.3f}{'':>10}{t_json / fwd:>11.2f}x")
    print(f"{'run_forward alone (baseline)':<46}{fwd:>11.3f}{'':>10}{1.0:>11.2f}x")
    print(f"{'read_flightlog alone (baseline)':<46}{t_read:>11.3f}{'':>10}{t_read / fwd:>11.2f}x")
    print()
    print(f"{'subprocess':<46}{'measured s':>11}{'':>10}{'vs validate':>12}")
    print(
        f"{'navhealth analyze LOG --json OUT (end to end)':<46}{t_cli:>11.3f}{'':>10}"
        f"{t_cli / t_validate:>11.2f}x"
    )
    print(f"{'navhealth validate LOG (start + read; baseline)':<46}{t_validate:>11.3f}{'':>10}"
          f"{1.0:>11.2f}x")  # fmt: skip
    print(f"{'python -c import navhealth.cli, .cycle':<46}{t_start:>11.3f}{'':>10}"
          f"{t_start / t_validate:>11.2f}x")  # fmt: skip
    print(f"(report JSON {json_kb:.0f} kB)")
    print()
    outside = t_cli - best
    rows = [
        ("analyze end to end minus analyze_flight", outside, TARGET_OUTSIDE_S),
        ("read_any(LOG, truth=False) (as analyze)", t_read_an, TARGET_READ_S),
        ("analyze --plots minus analyze", t_plots - t_cli, TARGET_PLOTS_S),
    ]
    print(f"{'cost beyond the cycle (issue 17 item 8)':<46}{'measured s':>11}{'target s':>10}")
    for name, t, target in rows:
        print(f"{name:<46}{t:>11.3f}{target:>10.1f}  {'met' if t <= target else 'NOT MET'}")
    print(f"{'numba cache files written by the first run':<46}{compiled:>11d}{0:>10d}")
    print(f"target met (cycle <= {TARGET_CYCLE_S:g} s): {best <= TARGET_CYCLE_S}")


if __name__ == "__main__":
    main()
