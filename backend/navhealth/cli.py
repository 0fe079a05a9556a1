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


def _read_log(path: str, *, truth: bool = False):  # noqa: ANN202 - FlightLog, imported lazily
    """The log at ``path`` in any format; ``truth.csv`` read only for ``truth=True``."""
    from navhealth.flightlog import FlightLogError, read_any

    p = Path(path)
    if not p.is_file():
        raise CliError(f"{path}: no such file")
    try:
        return read_any(p, truth=truth)  # any supported format, detected by content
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


def _lever_arm(text: str) -> tuple[float, ...]:
    try:
        arm = tuple(float(x) for x in text.split(","))
    except ValueError:
        arm = ()
    if len(arm) != 3:
        raise ValueError(f"--lever-arm must be X,Y,Z in metres (body FRD), got {text!r}")
    return arm


def cmd_simulate(args: argparse.Namespace) -> int:
    from navhealth.flightlog import write_flightlog
    from navhealth.simulation import (
        parse_fault,
        parse_gnss_correlated,
        parse_gnss_multipath,
        parse_imu_mismatch,
        simulate_flight,
    )

    try:
        faults = [parse_fault(f) for f in args.fault]
        true_model = _load_model(args.true_model) if args.true_model else None
        correlated = parse_gnss_correlated(args.gnss_correlated) if args.gnss_correlated else None
        if args.gnss_multipath:
            correlated = parse_gnss_multipath(args.gnss_multipath, correlated)
        mismatch = parse_imu_mismatch(args.imu_mismatch)
        t0 = time.perf_counter()
        _progress(
            f"simulating {args.duration:.0f} s of the {args.profile} profile at "
            f"{args.imu_hz:g} Hz IMU ..."
        )
        log = simulate_flight(
            duration_s=args.duration,
            profile=args.profile,
            airborne=args.airborne,
            gnss_correlated=correlated,
            imu_mismatch=mismatch,
            seed=args.seed,
            imu_hz=args.imu_hz,
            gnss_hz=args.gnss_hz,
            true_model=true_model,
            faults=faults,
            ideal=args.ideal,
            with_truth=args.truth,
            tail=args.tail,
            gnss_phase_s=args.gnss_phase,
            gnss_jitter_s=args.gnss_jitter,
            gnss_latency_s=args.gnss_latency,
            gnss_latency_declared=not args.gnss_latency_undeclared,
            lever_arm_m=_lever_arm(args.lever_arm),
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

    log = _read_log(args.log, truth=True)  # validation checks every member
    print(summarize(log))
    return 0


class _ProgressBar:
    """A one-line progress display on stderr for long work."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.t0 = time.perf_counter()

    def __call__(self, stage: str, fraction: float) -> None:
        filled = int(round(20 * fraction))
        bar = "#" * filled + "." * (20 - filled)
        end = "\n" if fraction >= 1.0 else ""
        print(
            f"\r{self.label} [{bar}] {100 * fraction:3.0f}% {stage:<15s}"
            f"{time.perf_counter() - self.t0:6.1f} s",
            end=end,
            file=sys.stderr,
            flush=True,
        )


def _summary_table(doc: dict) -> str:
    def num(x: float | None, fmt: str = "{:.3g}") -> str:
        return "-" if x is None else fmt.format(x)

    lines = [
        f"{doc['tail']} {doc['flight_id']}: {doc['duration_s']:.0f} s, "
        f"flight state {doc['summary']['state'].upper()}"
        + (" - INSUFFICIENT DATA" if doc.get("insufficient_data") else "")
    ]
    lines += [f"  insufficient data: {r}" for r in doc.get("insufficient_data_reasons") or []]
    lines.append(
        f"  {'unit':<11s} {'state':<12s} {'beta_S max':>10s} {'F_S max':>8s} "
        f"{'tol fail':>8s} {'1st viol':>8s} {'onset s':>8s}  identified tau [95 %]"
    )
    for name, v in doc["sensors"].items():
        if name in ("gnss", "baro"):
            fault = v.get("fault")
            what = (
                f"  {fault.get('channel', '')} {fault['kind']} {fault['magnitude']:.3g} "
                f"{fault['unit']}"
                if fault
                else ""
            )
            lines.append(
                f"  {name:<11s} {v['state']:<12s} {'':>10s} {'':>8s} {'':>8s} "
                f"{num(v.get('first_violation_s'), '{:.0f}'):>8s} "
                f"{num(v.get('onset_s'), '{:.0f}'):>8s}{what}"
            )
            continue
        idf = v.get("identified")
        if idf:
            lo, hi = idf["tau_ci_s"]
            tau = f"{idf['tau_s']:.0f} s [{lo:.0f}, {'inf' if hi is None else f'{hi:.0f}'}]"
        else:
            tau = f"- ({v.get('identified_reason', 'not identified')})"
        note = f" (affected by {v['affected_by']})" if v.get("affected_by") else ""
        note += f" (secondary to {v['secondary_to']})" if v.get("secondary_to") else ""
        fault = v.get("fault")
        if fault:
            note += f" [{fault['kind']} {fault['magnitude']:.3g} {fault['unit']}]"
        note += " (ambiguous)" if v.get("ambiguous") else ""
        note += " (insufficient data)" if v.get("insufficient_data") else ""
        lines.append(
            f"  {name:<11s} {v['state']:<12s} {num(v.get('beta_S_max')):>10s} "
            f"{num(v.get('F_S_max')):>8s} {num(v['tolerances']['F_S_failed']):>8s} "
            f"{num(v.get('first_violation_s'), '{:.0f}'):>8s} "
            f"{num(v.get('onset_s'), '{:.0f}'):>8s}  {tau}{note}"
        )
    lines.append(
        f"  {'channel':<11s} {'state':<12s} {'beta max':>10s} {'exceed':>8s} {'F max':>8s}"
    )
    for name, ch in doc["channels"].items():
        lines.append(
            f"  {name:<11s} {ch['state']:<12s} {num(ch['beta_max']):>10s} "
            f"{ch['beta_exceed_fraction']:8.3f} {num(ch['F_max']):>8s}"
        )
    lines.append(f"  glitches: {len(doc['glitches'])}")
    for w in doc.get("warnings", []):
        lines.append(f"  WARNING: {w}")
    if not doc["tolerances"]["sensors"].get("applies", True):
        lines.append(
            "  (tolerances for this profile: navhealth analyze LOG --calibrate, or "
            "navhealth calibrate --imu-hz R --gnss-hz R --cache)"
        )
    for a in doc["advisories"]:
        lines.append(f"  ADVISORY [{a['severity']}] {a['text']}")
    return "\n".join(lines)


def _write_plots(report, directory: str) -> list[Path]:  # noqa: ANN001
    import plotly.io as pio
    from plotly.offline import get_plotlyjs

    from navhealth.dashboard.figures import flight_figures
    from navhealth.series import flight_series

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    figs = flight_figures(flight_series(report))
    paths = []
    for i, (name, fig) in enumerate(figs.items()):
        path = out / f"{name}.html"
        if i == 0:  # plotly.js from the installed package, beside the figures: works offline
            (out / "plotly.min.js").write_text(get_plotlyjs(), encoding="utf-8")
        pio.write_html(fig, path, include_plotlyjs="plotly.min.js", full_html=True)
        paths.append(path)
    index = out / "index.html"
    links = "".join(f'<li><a href="{p.name}">{p.stem}</a></li>' for p in paths)
    index.write_text(
        f"<!doctype html><title>NavHealth figures</title><ul>{links}</ul>", encoding="utf-8"
    )
    return paths


def cmd_analyze(args: argparse.Namespace) -> int:
    import numpy as np

    from navhealth.cli_calibration import calibrate_for, calibration_cache
    from navhealth.cycle import analyze_flight
    from navhealth.diagnostics.calibration import CALIBRATION_SEED0
    from navhealth.diagnostics.profile import FlightProfile
    from navhealth.diagnostics.tolerances import tolerances_for

    log = _read_log(args.log)
    model = _load_model(args.model)
    _progress(f"{args.log}: {log.manifest.flight_id}, {log.duration_s:.0f} s of data")
    cache = calibration_cache()
    profile = FlightProfile.of_log(log)
    if args.calibrate and not tolerances_for(model, profile, cache)["applies"]:
        _progress(f"no tolerances calibrated for {profile.describe()} and this model: calibrating")
        calibrate_for(
            model,
            profile,
            hours=args.calibration_hours,
            seed0=CALIBRATION_SEED0,
            flight_s=3600.0,
            cache=cache,
        )
    try:
        report = analyze_flight(log, model, progress=_ProgressBar("cycle"), calibrations=cache)
    except ValueError as exc:
        raise CliError(f"{args.log}: analysis failed: {exc}") from None
    doc = report.to_json()
    print(_summary_table(doc))
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
        print(f"report: {args.json}")
    if args.trajectory:
        cols, data = report.trajectory_rows()
        np.savetxt(
            args.trajectory, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g"
        )
        print(f"trajectory: {args.trajectory} ({len(data)} rows)")
    if args.plots:
        paths = _write_plots(report, args.plots)
        print(f"figures: {len(paths)} HTML files in {args.plots}/ (open index.html)")
    return 0


def _likelihood_job(
    path: str, model: dict, extra: dict | None = None, analyse: bool = True,
    progress: bool = False,
) -> tuple[str, float, list[str], dict[str, dict]]:  # fmt: skip
    """One flight of ``identify --method likelihood`` (runs in a worker process).

    With ``analyse``: the flight's decisions first, and nothing more when a unit failed.
    Then its log-likelihood curve over each sensor's tau on the grid, or with ``extra``
    (sensor -> list, a refinement) at those tau values only.
    """
    from navhealth.cycle import CycleOptions, analyze_flight
    from navhealth.identification.refilter import flight_tau_likelihoods
    from navhealth.sensor_model import parse_model

    log, prior = _read_log(path), parse_model(model)
    fid = log.manifest.flight_id
    bar = _ProgressBar(f"{fid}") if progress else None
    failed: list[str] = []
    head = 0.0
    options = CycleOptions().filter
    if analyse:
        head = 0.1
        rep = analyze_flight(log, prior, progress=lambda st, f: bar(st, head * f) if bar else None)
        failed, options = rep.summary()["failed"], rep.options.filter
        if failed:
            if bar:
                bar("excluded", 1.0)
            return fid, log.duration_s, failed, {}

    def step(done: int, total: int) -> None:
        if bar:
            bar(f"tau run {done}/{total}", head + (1 - head) * done / total)

    curves = flight_tau_likelihoods(log, prior, options=options, taus=extra, progress=step)
    return fid, log.duration_s, [], {s: c.to_json() for s, c in curves.items()}


def _identify_by_likelihood(args: argparse.Namespace, prior, versions: dict):  # noqa: ANN001, ANN202
    """Pool the flights' likelihood curves per sensor (refined where needed), tune once."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    from navhealth.identification import TauLikelihood
    from navhealth.identification.likelihood import GRID_FACTORS
    from navhealth.identification.unit_model import identify_unit_model
    from navhealth.sensor_model import SENSORS

    t0 = time.perf_counter()
    jobs = max(1, min(args.jobs, len(args.logs)))
    _progress(
        f"identify: {len(args.logs)} flight(s), each analysed and then re-filtered "
        f"{1 + (len(GRID_FACTORS) - 1) * len(SENSORS)} times (tau grid per sensor), "
        f"{jobs} process(es)"
    )
    pool = ProcessPoolExecutor(jobs, mp_context=get_context("spawn")) if jobs > 1 else None

    def run_pass(paths: list[str], taus: dict, extra: dict | None, analyse: bool) -> list:
        data = prior.with_taus(taus).to_dict()
        changed = [f"{s} {tau:.0f} s" for s, tau in taus.items() if tau != prior_taus[s]]
        what = ("first pass" if analyse else "grid") if extra is None else "refinement"
        what += f" ({', '.join(changed)})" if changed else ""
        if pool is None:
            return [_likelihood_job(p, data, extra, analyse, progress=True) for p in paths]
        futs = [pool.submit(_likelihood_job, p, data, extra, analyse) for p in paths]
        out = []
        for n, fut in enumerate(futs, start=1):
            out.append(fut.result())
            fid, _, failed, _ = out[-1]
            note = f"excluded: {', '.join(failed)} failed" if failed else "done"
            _progress(f"{what}: flight {n}/{len(futs)} {fid}: {note} "
                      f"({time.perf_counter() - t0:.0f} s)")  # fmt: skip
        return out

    prior_taus = {s: prior.axis(s).tau_s for s in SENSORS}
    try:
        first = run_pass(list(args.logs), prior_taus, None, True)
        used = [(p, r) for p, r in zip(args.logs, first, strict=True) if not r[2]]
        for fid, _, failed, _ in first:
            if failed:
                print(f"  {fid}: left out of the pool ({', '.join(failed)} failed on it)")

        def curves(res: list) -> list[dict]:
            return [{s: TauLikelihood.from_json(c) for s, c in r[3].items()} for r in res]

        def refilter(taus: dict, extra: dict | None) -> list[dict]:
            return curves(run_pass([p for p, _ in used], dict(taus), extra, False))

        # the pooling, refinement and one-at-a-time adoption the service runs too
        result = identify_unit_model(
            prior,
            curves([r for _, r in used]),
            refilter,
            flights=[r[0] for _, r in used],
            excluded=[r[0] for r in first if r[2]],
            versions=versions,
            k_sd=args.k_sd,
        )
        if result.adopted:
            print("  adopted one at a time, the others re-identified each time: "
                  + ", ".join(result.adopted))  # fmt: skip
    except ValueError as exc:
        raise CliError(str(exc)) from None
    finally:
        if pool is not None:
            pool.shutdown()
    return result.model, f"likelihood over {len(used)} flight(s)"


def cmd_identify(args: argparse.Namespace) -> int:
    from navhealth import ALGORITHM_VERSION, __version__
    from navhealth.cycle import analyze_flight
    from navhealth.identification import AcfEstimate, iterate_tuning, pool
    from navhealth.sensor_model import SENSORS

    # the ACF route keeps the logs for its iterations; the likelihood's workers read their own
    logs = [_read_log(p) for p in args.logs] if args.method == "acf" else []
    manifests = [lg.manifest for lg in logs] or [_read_log(p).manifest for p in args.logs]
    units = {m.imu_serial or f"tail {m.tail}" for m in manifests}
    if len(units) > 1:
        raise CliError(
            "the logs come from different IMU units (" + ", ".join(sorted(units)) + "); "
            "identify pools one unit at a time"
        )
    if not args.k_sd > 0:
        raise CliError(f"--k-sd must be positive, got {args.k_sd}")
    prior = _load_model(args.model)
    versions = {"navhealth": __version__, "algorithm": ALGORITHM_VERSION}
    if args.method == "likelihood":
        tuned, how = _identify_by_likelihood(args, prior, versions)
    else:
        flights = [m.flight_id for m in manifests]

        def run(model):  # noqa: ANN001, ANN202
            acfs: dict[str, list] = {s: [] for s in SENSORS}
            for n, lg in enumerate(logs):
                bar = _ProgressBar(f"flight {n + 1}/{len(logs)}")
                rep = analyze_flight(lg, model, progress=bar)
                for s in SENSORS:
                    acf = rep.sensors[s].get("acf")
                    if acf:
                        acfs[s].append(AcfEstimate.from_json(acf))
            out = {}
            for s in SENSORS:
                if acfs[s]:
                    out[s] = pool(acfs[s], tau_prior_s=model.axis(s).tau_s)
            return out

        try:
            tuned, history = iterate_tuning(
                run, prior, flights=flights, versions=versions, k_sd=args.k_sd
            )
        except ValueError as exc:
            raise CliError(str(exc)) from None
        how = f"ACF, {len(history)} iteration(s) over {len(logs)} flight(s)"
    Path(args.out).write_text(json.dumps(tuned.to_dict(), indent=1) + "\n", encoding="utf-8")
    block = tuned.identified or {}
    for s in SENSORS:
        e = block.get(s)
        if not e or e.get("tau_s") is None:
            print(f"  {s:8s} not identified: {(e or {}).get('reason') or 'no estimate'}")
            continue
        ci = e.get("tau_ci_s") or [None, None]
        tau = e.get("tau_s")
        lo = "-" if ci[0] is None else f"{ci[0]:.0f}"
        hi = "inf" if ci[1] is None else f"{ci[1]:.0f}"
        print(
            f"  {s:8s} tau {'-' if tau is None else f'{tau:.0f}'} s [{lo}, {hi}]"
            f"  {'ADOPTED' if e.get('adopted') else 'kept prior'}: {e.get('reason', '')}"
        )
    print(f"tuned model ({how}): {args.out}")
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
        description="Simulate a flight (manoeuvring, transport, fast jet or helicopter) and "
        "write a v1 flight log.",
    )
    s.add_argument("out", metavar="OUT.zip", help="output flight log")
    s.add_argument(
        "--duration",
        type=float,
        default=3600.0,
        help="seconds (600 to 36000; airborne 60 to 36000)",
    )
    s.add_argument(
        "--profile",
        default="manoeuvring",
        choices=["manoeuvring", "transport", "fast-jet", "helicopter"],
        help="flight profile (default manoeuvring; docs/simulation.md)",
    )
    s.add_argument(
        "--airborne",
        action="store_true",
        help="start in cruise, no ground phases (not for manoeuvring)",
    )
    s.add_argument(
        "--gnss-correlated",
        metavar="SIGMA_M:TAU_S[:SIGMA_MPS[:TAU_V_S]]",
        help="Gauss-Markov GNSS position (and velocity) errors on top of the white noise; "
        "sigma one number or N,E,D; velocity default SIGMA_M/TAU_S with TAU_S",
    )
    s.add_argument(
        "--gnss-multipath",
        metavar="RATE_PER_H:SIGMA_M[:MEAN_S]",
        help="multipath jumps: held position offsets ~N(0, SIGMA_M) per axis, Poisson at "
        "RATE_PER_H, exponential durations of mean MEAN_S (default 30)",
    )
    s.add_argument(
        "--imu-mismatch",
        default="none",
        metavar="LEVEL",
        help="true IMU errors from another model than the true model's: none (default), "
        "moderate, strong, with optional +g (gyro g-sensitivity 1 deg/h/g)",
    )
    s.add_argument("--seed", type=int, default=0, help="random seed (trajectory and errors)")
    s.add_argument("--imu-hz", type=float, default=100.0, help="IMU rate [Hz]")
    s.add_argument("--gnss-hz", type=float, default=10.0, help="GNSS rate [Hz], up to the IMU rate")
    s.add_argument(
        "--gnss-phase",
        type=float,
        default=0.0,
        metavar="S",
        help="time of the first fix [s], in [0, 1/gnss-hz): offset of the GNSS grid from the IMU's",
    )
    s.add_argument(
        "--gnss-jitter",
        type=float,
        default=0.0,
        metavar="S",
        help="standard deviation of the fix times' white jitter [s], at most 0.1/gnss-hz",
    )
    s.add_argument(
        "--gnss-latency",
        type=float,
        default=0.0,
        metavar="S",
        help="receiver latency [s], 0 to 2: fixes stamped this long after their validity "
        "(declared in the manifest's gnss.latency_s unless --gnss-latency-undeclared)",
    )
    s.add_argument(
        "--gnss-latency-undeclared",
        action="store_true",
        help="late stamps without gnss.latency_s in the manifest (an unknown latency)",
    )
    s.add_argument(
        "--lever-arm",
        default="0,0,0",
        metavar="X,Y,Z",
        help="GNSS antenna relative to the IMU, body FRD [m], each within ±100 "
        "(written into the manifest's gnss.lever_arm_m)",
    )
    s.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SENSOR:KIND:START:MAG[:DUR]",
        help="inject a fault, e.g. accel_x:step:500:20sigma (repeatable). KIND: step, ramp "
        "(MAG SI or Nsigma), noise (MAG a factor on the noise), stuck (no MAG), tau (MAG s, "
        "IMU), spikes (GNSS/baro), scale (IMU: output times 1+MAG from START, MAG a fraction "
        "or Nppm, e.g. gyro_z:scale:500:5000ppm); docs/simulation.md",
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
    a.add_argument("--plots", metavar="DIR", help="write the flight's figures (HTML) here")
    a.add_argument(
        "--calibrate",
        action="store_true",
        help="when no tolerances are calibrated for this flight's IMU/GNSS rates and model, "
        "calibrate them first (Monte Carlo, minutes; kept in the calibration cache)",
    )
    a.add_argument(
        "--calibration-hours", type=int, default=50, help="flights of --calibrate (default 50)"
    )
    a.set_defaults(func=cmd_analyze)

    i = sub.add_parser(
        "identify",
        help="identify Gauss-Markov parameters over flights and write a tuned model",
        description="Pool the identification over flights of one IMU unit, apply the tuning "
        "rules (iterated) and write a complete sensor model; exit 0 even when nothing is adopted.",
    )
    i.add_argument("logs", metavar="LOG", nargs="+")
    i.add_argument("--out", metavar="M.json", required=True, help="tuned model output")
    i.add_argument("--model", metavar="PRIOR", help="prior sensor model (JSON or preset)")
    i.add_argument(
        "--method",
        choices=("likelihood", "acf"),
        default="likelihood",
        help="likelihood (default): each flight re-filtered over a tau grid per sensor, the "
        "innovation log-likelihoods summed over flights; acf: pool the analyses' "
        "autocorrelations (fast, but biased for weakly observable states, docs/validation.md)",
    )
    i.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    i.add_argument(
        "--k-sd", type=float, default=2.0, help="adopt a tau only beyond this many sd (default 2)"
    )
    i.set_defaults(func=cmd_identify)

    __import__("navhealth.cli_calibration").cli_calibration.add_command(sub)
    __import__("navhealth.cli_service").cli_service.add_commands(sub)  # service commands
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
    # run the imported module's main, so that `python -m navhealth.cli` raises and catches the
    # one CliError class the sub-command modules import (not a second one in __main__)
    from navhealth.cli import main as _main

    sys.exit(_main())
