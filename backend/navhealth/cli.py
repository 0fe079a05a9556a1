"""The ``navhealth`` command line (../shared/DESIGN.md section 7).

Every command prints a clear message and exits 2 on bad input; no tracebacks for user errors.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

EXIT_BAD_INPUT = 2


class CliError(Exception):
    """A user-facing error: printed without a traceback, exit status 2."""


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _read_log(path: str):  # noqa: ANN202 - FlightLog, imported lazily
    from navhealth.flightlog import FlightLogError, read_flightlog

    p = Path(path)
    if not p.is_file():
        raise CliError(f"{path}: no such file")
    try:
        return read_flightlog(p)
    except FlightLogError as exc:
        raise CliError(f"{path}: not a valid flight log\n{exc}") from None


def _load_model(spec: str | None):  # noqa: ANN202
    from navhealth.sensor_model import default_model, load_model

    if spec is None:
        return default_model()
    try:
        return load_model(spec)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def cmd_simulate(args: argparse.Namespace) -> int:
    from navhealth.flightlog import write_flightlog
    from navhealth.simulation import parse_fault, simulate_flight

    try:
        faults = [parse_fault(f) for f in args.fault]
        true_model = _load_model(args.true_model) if args.true_model else None
        t0 = time.perf_counter()
        _progress(f"simulating {args.duration:.0f} s at {args.imu_hz:g} Hz IMU ...")
        log = simulate_flight(
            duration_s=args.duration,
            seed=args.seed,
            imu_hz=args.imu_hz,
            gnss_hz=args.gnss_hz,
            true_model=true_model,
            faults=faults,
            ideal=args.ideal,
            with_truth=args.truth,
            tail=args.tail,
        )
    except ValueError as exc:
        raise CliError(str(exc)) from None
    write_flightlog(args.out, log)
    size = Path(args.out).stat().st_size
    print(
        f"wrote {args.out}: {log.manifest.tail} {log.manifest.flight_id}, "
        f"{log.duration_s:.0f} s, {len(log.imu.t)} IMU / {len(log.gnss.t)} GNSS rows, "
        f"{len(faults)} fault(s){', with truth' if args.truth else ''}, {size / 1e6:.1f} MB "
        f"in {time.perf_counter() - t0:.1f} s"
    )
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from navhealth.flightlog import summarize

    log = _read_log(args.log)
    print(summarize(log))
    return 0


def cmd_analyze(args: argparse.Namespace) -> int:
    import numpy as np

    from navhealth.cycle import analyze_flight

    log = _read_log(args.log)
    model = _load_model(args.model)
    _progress(
        f"{args.log}: {log.manifest.flight_id}, {log.duration_s:.0f} s; running the cycle ..."
    )
    t0 = time.perf_counter()
    try:
        report = analyze_flight(log, model)
    except ValueError as exc:
        raise CliError(f"{args.log}: analysis failed: {exc}") from None
    doc = report.to_json()
    _progress(f"cycle done in {time.perf_counter() - t0:.1f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
        print(f"report: {args.json}")
    if args.trajectory:
        cols, data = report.trajectory_rows()
        np.savetxt(
            args.trajectory, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g"
        )
        print(f"trajectory: {args.trajectory} ({len(data)} rows)")
    for name, ch in doc["channels"].items():
        print(
            f"  {name:11s} beta_max {ch['beta_max']:9.2f}  exceed {ch['beta_exceed_fraction']:.3f}"
            f"  F_max {ch['F_max'] or float('nan'):6.2f}  {ch['state']}"
        )
    if not args.json:
        print(json.dumps(doc, allow_nan=False))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="navhealth",
        description="NavHealth: condition monitoring of INS/GNSS navigation complexes.",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    s = sub.add_parser(
        "simulate",
        help="simulate a flight log (format v1)",
        description="Simulate a maneuvering flight and write a v1 flight log.",
    )
    s.add_argument("out", metavar="OUT.zip", help="output flight log")
    s.add_argument("--duration", type=float, default=3600.0, help="seconds (600 to 36000)")
    s.add_argument("--seed", type=int, default=0, help="random seed (trajectory and errors)")
    s.add_argument("--imu-hz", type=float, default=100.0, help="IMU rate [Hz]")
    s.add_argument("--gnss-hz", type=float, default=10.0, help="GNSS rate [Hz], 1 to 10")
    s.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SENSOR:KIND:START:MAG[:DUR]",
        help="inject a fault, e.g. accel_x:step:500:20sigma (repeatable)",
    )
    s.add_argument("--true-model", metavar="M.json", help="true sensor model (JSON or preset)")
    s.add_argument("--truth", action="store_true", help="add truth.csv")
    s.add_argument("--ideal", action="store_true", help="no sensor errors at all")
    s.add_argument("--tail", default="SIM-0001", help="aircraft tail")
    s.set_defaults(func=cmd_simulate)

    v = sub.add_parser(
        "validate",
        help="validate a flight log",
        description="Exit 0 with a summary line, or 2 with every problem found.",
    )
    v.add_argument("log", metavar="LOG")
    v.set_defaults(func=cmd_validate)

    a = sub.add_parser(
        "analyze",
        help="run the unified cycle on a flight",
        description="Forward filter, record, smoother and diagnosis of one flight.",
    )
    a.add_argument("log", metavar="LOG")
    a.add_argument("--model", metavar="M", help="sensor model JSON path or preset name")
    a.add_argument("--json", metavar="OUT.json", help="write the report here")
    a.add_argument("--trajectory", metavar="OUT.csv", help="smoothed and filtered trajectory")
    a.add_argument("--plots", metavar="DIR", help="(reserved) figures directory")
    a.set_defaults(func=cmd_analyze)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``navhealth`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except CliError as exc:
        print(f"navhealth {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
