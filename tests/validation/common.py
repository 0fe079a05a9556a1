"""Shared helpers of the Monte-Carlo validations (``make validate``).

Every study module in :mod:`studies` defines ``NAME``, ``TITLE``, ``plan(quick)`` (flight count,
flight length and the estimated CPU seconds) and ``run(ctx)`` returning a :class:`Section`.
Flights are simulated and analysed in worker processes (``ctx.map``); workers return small
dicts of numbers, never the reports themselves.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: CPU seconds of one simulated flight-hour through the complete cycle (sim + analysis), measured
SECONDS_PER_FLIGHT_HOUR = 3.0


@dataclass
class Check:
    """One acceptance line: the criterion quoted from the issue and whether it was met."""

    criterion: str
    passed: bool
    measured: str

    def line(self) -> str:
        mark = "PASS" if self.passed else "FAIL"
        return f"- **{mark}** — {self.criterion} — measured: {self.measured}"


@dataclass
class Section:
    """A study's part of docs/validation.md."""

    name: str
    title: str
    body: str
    checks: list[Check] = field(default_factory=list)
    seeds: str = ""
    flight_hours: float = 0.0
    runtime_s: float = 0.0
    notes: str = ""

    def markdown(self, date: str, revision: str = "unknown") -> str:
        head = [
            f"## {self.title}",
            "",
            f"Command: `make validate` (all studies) or "
            f"`.venv/bin/python tests/validation/run.py --only {self.name}`. "
            f"Run {date} on code {revision}; seeds {self.seeds}; "
            f"{self.flight_hours:.1f} simulated flight-hours; "
            f"runtime {self.runtime_s:.0f} s.",
            "",
        ]
        checks = ["**Acceptance**", ""] + [c.line() for c in self.checks] + [""]
        notes = ["**Notes.** " + self.notes, ""] if self.notes else []
        return "\n".join(head + checks + [self.body, ""] + notes)


@dataclass
class Context:
    """What a study gets: the worker pool, the mode and where figures go."""

    executor: Executor | None
    quick: bool
    figdir: Path
    figrel: str
    log: Callable[[str], None] = print

    def map(
        self,
        fn: Callable[..., Any],
        args: Sequence[tuple],
        label: str,
        kwargs: dict[str, Any] | None = None,
    ) -> list[Any]:
        """Run ``fn(*a, **kwargs)`` for every ``a`` in the pool, printing progress; results in
        order."""
        kw = kwargs or {}
        t0 = time.perf_counter()
        n = len(args)
        out: list[Any] = [None] * n
        if self.executor is None:
            for i, a in enumerate(args):
                out[i] = fn(*a, **kw)
                self._progress(label, i + 1, n, t0)
            return out
        futs = {self.executor.submit(fn, *a, **kw): i for i, a in enumerate(args)}
        for done, f in enumerate(as_completed(futs), 1):
            out[futs[f]] = f.result()
            self._progress(label, done, n, t0)
        return out

    def _progress(self, label: str, done: int, n: int, t0: float) -> None:
        el = time.perf_counter() - t0
        step = max(1, n // 10)
        if done == n or done % step == 0:
            eta = el / done * (n - done)
            self.log(f"    {label}: {done}/{n} flights, {el:.0f} s elapsed, ~{eta:.0f} s left")


def rms(e: np.ndarray, axis: int = 0) -> np.ndarray:
    return np.sqrt(np.mean(np.asarray(e) ** 2, axis=axis))


def table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A markdown table; floats printed with 4 significant digits."""

    def fmt(v: Any) -> str:
        if isinstance(v, float | np.floating):
            if not math.isfinite(v):
                return "–"
            return f"{v:.4g}"
        return "–" if v is None else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def savefig(fig: Any, ctx: Context, name: str) -> str:
    """Save a matplotlib figure (small PNG) and return the markdown image line."""
    path = ctx.figdir / f"{name}.png"
    fig.savefig(path, dpi=80)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return f"![{name}]({ctx.figrel}/{name}.png)"


def pyplot():
    """matplotlib.pyplot with the non-interactive backend, or None when not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


def upper95_rate(events: int, trials: float) -> float:
    """One-sided 95 % Clopper-Pearson upper bound of a rate per trial."""
    from scipy.stats import beta

    n = int(round(trials))
    if events >= n:
        return 1.0
    return float(beta.ppf(0.95, events + 1, n - events))


def cycle_flight(
    seed: int,
    T: float,
    faults: Sequence[str] = (),
    *,
    true_model: dict | None = None,
    model: dict | None = None,
    vel_onset: float | None = None,
    keep_acf: bool = False,
    truth_ident: bool = False,
    gnss_hz: float = 10.0,
    calibration_dir: str | None = None,
) -> dict:
    """Simulate one flight, run the complete cycle; a compact summary of the report.

    ``calibration_dir``: a :class:`CalibrationCache` directory the analysis looks in for
    tolerances calibrated for the flight's profile (the report's ``warnings`` say when none).
    """
    from navhealth.cycle import analyze_flight
    from navhealth.diagnostics.channels import eta2, window_means
    from navhealth.diagnostics.decision import CAUSAL_NOTE
    from navhealth.sensor_model import default_model, parse_model
    from navhealth.simulation import simulate_flight

    tm = parse_model(true_model) if true_model else default_model()
    fm = parse_model(model) if model else default_model()
    log = simulate_flight(duration_s=T, seed=seed, true_model=tm, faults=list(faults),
                          with_truth=truth_ident, gnss_hz=gnss_hz)  # fmt: skip
    cache = None
    if calibration_dir is not None:
        from navhealth.diagnostics.calibration_cache import CalibrationCache

        cache = CalibrationCache(calibration_dir)
    rep = analyze_flight(log, fm, calibrations=cache)
    js = rep.to_json()
    out: dict[str, Any] = {
        "seed": seed,
        "hours": T / 3600.0,
        "warnings": js.get("warnings", []),
        "tolerance_source": js["tolerances"]["sensors"].get("source"),
        "summary": js["summary"],
        "states": {k: v["state"] for k, v in js["sensors"].items()},
        "first": {k: v.get("first_violation_s") for k, v in js["sensors"].items()},
        "onset": {k: v.get("onset_s") for k, v in js["sensors"].items()},
        # dated by causal evidence (else by the backward statistic, which sees a fault early)
        "causal": {
            k: any(e.get("note") == CAUSAL_NOTE for e in v.get("evidence") or [])
            for k, v in js["sensors"].items()
        },
        "affected_by": {k: v.get("affected_by") for k, v in js["sensors"].items()},
        "ambiguous": {k: v.get("ambiguous") for k, v in js["sensors"].items()},
        "F_S_max": {k: v.get("F_S_max") for k, v in js["sensors"].items()},
        "F_S_tol": {
            k: (v.get("tolerances") or {}).get("F_S_failed") for k, v in js["sensors"].items()
        },  # fmt: skip
        "channels": {
            k: {
                f: v.get(f)
                for f in (
                    "state",
                    "first_violation_s",
                    "onset_s",
                    "beta_mean",
                    "beta_exceed_fraction",
                    "F_max",
                )
            }
            for k, v in js["channels"].items()
        },  # fmt: skip
        "glitches": js["glitches"],
        "identified": {
            k: v.get("identified") for k, v in js["sensors"].items() if "identified" in v
        },  # fmt: skip
    }
    if keep_acf:
        out["acf"] = {k: v.get("acf") for k, v in js["sensors"].items() if "acf" in v}
        sm = rep.smoothed
        out["beta_s_mean"] = {
            k: float(np.nanmean(sm.beta_s[:, 9 + s]))
            for s, k in enumerate(("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z"))
        }
    if vel_onset is not None:  # first non-overlapping window of a velocity channel over eta^2
        rec = rep.record
        first = {}
        N = rep.options.window
        tol = eta2(N, rep.options.tolerance_rule)
        for j, ch in enumerate(rec.channels):
            if not ch.startswith("gnss_vel"):
                continue
            ok = np.isfinite(rec.beta[:, j])
            tt = rec.t[ok]
            F = window_means(rec.beta[:, j], N)
            t_end = tt[N - 1 :: N][: len(F)]
            hit = np.flatnonzero((F > tol) & (t_end >= vel_onset))
            first[ch] = float(t_end[hit[0]]) if hit.size else None
        out["vel_F_first"] = first
    if truth_ident:
        out["truth_err"] = (log.truth.gyro_err[rep.record.k], log.truth.accel_err[rep.record.k])
    return out
