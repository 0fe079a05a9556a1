"""``navhealth calibrate`` and the on-demand calibration of ``navhealth analyze --calibrate``.

Calibrations made for a model and a flight profile are kept in a cache directory,
``$NAVHEALTH_CALIBRATION_DIR`` or ``~/.cache/navhealth/calibrations``, where every later
analysis of a flight of that profile with that model finds them.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from navhealth.diagnostics.calibration_cache import CalibrationCache
    from navhealth.diagnostics.profile import FlightProfile
    from navhealth.sensor_model import SensorModel


def calibration_cache() -> CalibrationCache:
    """The CLI's cache of calibrated tolerances."""
    from navhealth.diagnostics.calibration_cache import CalibrationCache

    where = os.environ.get("NAVHEALTH_CALIBRATION_DIR")
    return CalibrationCache(where or Path.home() / ".cache" / "navhealth" / "calibrations")


def calibrate_for(
    model: SensorModel,
    profile: FlightProfile,
    *,
    hours: int,
    seed0: int,
    flight_s: float,
    cache: CalibrationCache | None = None,
) -> dict[str, Any]:
    """Calibrate ``model`` for ``profile`` (its calibration flights' profile) with a progress
    bar; the ``tolerances`` block, also kept in ``cache`` when given (through
    :func:`~navhealth.diagnostics.on_demand.calibrate_and_cache`, the function the service's
    calibration job runs)."""
    from navhealth.cli import CliError, _ProgressBar
    from navhealth.diagnostics.calibration import calibrate
    from navhealth.diagnostics.on_demand import CalibrationSize, calibrate_and_cache

    cal = profile.calibration_profile()
    bar = _ProgressBar(f"calibration {cal.describe()}")

    def progress(i: int, n: int) -> None:
        bar(f"{i}/{n} flights", i / n)

    try:
        if cache is not None:
            size = CalibrationSize(flights=hours, flight_s=flight_s, seed0=seed0)
            return calibrate_and_cache(
                model, profile, cache=cache, size=size, progress=progress
            ).block
        return calibrate(
            model,
            flight_hours=hours,
            profile=cal,
            flight_s=flight_s,
            seed0=seed0,
            progress=progress,
        )
    except ValueError as exc:
        raise CliError(str(exc)) from None


def cmd_calibrate(args: argparse.Namespace) -> int:
    from navhealth.cli import CliError, _load_model
    from navhealth.diagnostics.profile import CALIBRATION_CLASS, FlightProfile, model_fingerprint

    if not args.out and not args.cache:
        raise CliError("say where the tolerances go: --out M.json, --cache, or both")
    model = _load_model(args.model)
    t0 = time.perf_counter()
    profile = FlightProfile(args.imu_hz, args.gnss_hz, CALIBRATION_CLASS)
    cache = calibration_cache() if args.cache else None
    tol = calibrate_for(
        model, profile, hours=args.hours, seed0=args.seed0, flight_s=args.flight_s, cache=cache
    )
    for name, thr in tol["sensors"].items():
        print(f"  {name:8s} F_S failed > {thr['failed']:.3g}, degraded > {thr['degraded']:.3g}")
    if args.out:
        data = model.to_dict()
        data["tolerances"] = tol
        Path(args.out).write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        print(f"model with tolerances: {args.out}")
    if cache is not None:
        cached = cache.path(model_fingerprint(model), profile.calibration_profile())
        print(f"cached for {profile.describe()}: {cached}")
    print(f"calibrated in {time.perf_counter() - t0:.0f} s")
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    """The ``calibrate`` sub-command."""
    c = sub.add_parser(
        "calibrate",
        help="calibrate the per-sensor tolerances of a model by Monte Carlo",
        description="Simulate healthy flights with the model at the given IMU and GNSS rates, "
        "fit the flight maxima of F_S, and write the model with its tolerances (false-alarm "
        "budget 1e-3 failed, 4e-3 degraded per unit and flight-hour) and/or keep them in the "
        "calibration cache ($NAVHEALTH_CALIBRATION_DIR or ~/.cache/navhealth/calibrations), "
        "where analyses of flights of that profile find them.",
    )
    c.add_argument("--model", metavar="M", help="sensor model JSON or preset (default mid-grade)")
    c.add_argument("--hours", type=int, default=50, help="healthy flights (default 50)")
    c.add_argument(
        "--flight-s", type=float, default=3600.0, help="length of each flight [s] (default 3600)"
    )
    c.add_argument("--imu-hz", type=float, default=100.0, help="IMU rate [Hz] (default 100)")
    c.add_argument("--gnss-hz", type=float, default=10.0, help="GNSS rate [Hz] (default 10)")
    c.add_argument("--seed0", type=int, default=900_000, help="first seed of the flights")
    c.add_argument("--out", metavar="M.json", help="output model with tolerances")
    c.add_argument("--cache", action="store_true", help="keep them in the calibration cache")
    c.set_defaults(func=cmd_calibrate)
