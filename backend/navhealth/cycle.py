"""The unified cycle on one flight: flight log + sensor model -> Report (pure).

Steps 1-3 (forward U-D filtering with channel-wise statistics, the record, backward smoothing)
run here; the per-sensor diagnosis, identification and decisions (steps 4-6) extend the same
report (``sensors``, ``advisories``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navhealth import ALGORITHM_VERSION, __version__
from navhealth.diagnostics.calibration_cache import CalibrationCache
from navhealth.diagnostics.channels import BETA_GROSS, GAMMA2, channel_statistics, eta2
from navhealth.diagnostics.decision import (
    UnitDecision,
    advisories,
    aiding_decisions,
    attribute_to_aiding,
    channel_state,
    refine_onsets,
    sensor_decisions,
    sensor_state,
)
from navhealth.diagnostics.hypotheses import FaultHypothesis
from navhealth.diagnostics.isolation import apply_isolation, isolate_faults
from navhealth.diagnostics.profile import FlightProfile
from navhealth.diagnostics.sensors import (
    SensorSeries,
    correction_cusum,
    estimate_envelope,
    sensor_series,
)
from navhealth.diagnostics.sufficiency import mark_insufficient
from navhealth.diagnostics.tolerances import tolerance_source, tolerances_for
from navhealth.estimation import (
    CHANNELS,
    I_SENSORS,
    FilterOptions,
    ForwardRecord,
    SmoothedFlight,
    run_forward,
    smooth,
)
from navhealth.flightlog.log import FlightLog, Manifest
from navhealth.flightlog.reader import TRUTH_COLUMNS
from navhealth.flightlog.units import WARNINGS_KEY as UNIT_WARNINGS
from navhealth.kinematics.rotations import quat_to_euler
from navhealth.sensor_model import SENSORS, SensorModel

REPORT_SCHEMA = "navhealth.report/1"
#: a sensor state is used for identification where P_kk|E <= OBSERVABLE_RATIO * sigma_prior^2
OBSERVABLE_RATIO = 0.5
#: the identification fit leaves out lags below this fraction of the prior tau (tail fit,
#: free amplitude): where the model is wrong, the smoother's error lag covariance is the
#: model's, and its misfit sits at the short lags (docs/validation.md)
TAIL_SKIP_FRAC = 0.2


@dataclass
class CycleOptions:
    """Settings of the whole cycle, stored in the report."""

    filter: FilterOptions = field(default_factory=FilterOptions)
    window: int = 30
    tolerance_rule: str = "3sigma"


@dataclass
class Report:
    """Result of the unified cycle on one flight."""

    log: FlightLog
    model: SensorModel
    record: ForwardRecord
    smoothed: SmoothedFlight
    channels: dict[str, Any]
    sensors: dict[str, Any]
    glitches: list[dict[str, Any]]
    options: CycleOptions
    advisories: list[dict[str, Any]] = field(default_factory=list)
    tolerances: dict[str, Any] = field(default_factory=dict)
    #: why some statistic had too little data (diagnostics.sufficiency); empty when none
    insufficient: list[str] = field(default_factory=list)
    #: the flight's measured rates and class, as the tolerances were matched against them
    profile: FlightProfile | None = None

    def to_json(self) -> dict[str, Any]:
        """The ``navhealth.report/1`` document (../shared/DESIGN.md section 6)."""
        m = self.log.manifest
        return jsonable(
            {
                "schema": REPORT_SCHEMA,
                "tail": m.tail,
                "flight_id": m.flight_id,
                "start_utc": m.start_utc,
                "duration_s": self.log.duration_s,
                "imu_serial": m.imu_serial,
                "gnss_serial": m.gnss_serial,
                "source_format": m.extra.get("source_format", "navhealth.flightlog/1"),
                "height_reference": m.height_reference,
                "source_notes": source_notes(m),
                "channels": self.channels,
                "sensors": self.sensors,
                "glitches": self.glitches,
                "advisories": self.advisories,
                "summary": self.summary(),
                "flight_profile": (self.profile or FlightProfile.of_log(self.log)).to_json(),
                "warnings": [
                    *self.tolerances.get("warnings", []),
                    *m.extra.get(UNIT_WARNINGS, []),  # the reader's unit evidence (issue 16)
                ],
                "insufficient_data": bool(self.insufficient),
                "insufficient_data_reasons": list(self.insufficient),
                "tolerances": {
                    "gamma2": GAMMA2,
                    "eta2_N": eta2(self.options.window, self.options.tolerance_rule),
                    "N": self.options.window,
                    "rule": self.options.tolerance_rule,
                    "beta_gross": BETA_GROSS,
                    "sensors": self.tolerances,
                    "source": tolerance_source(self.tolerances, self.model, self.profile)
                    if self.tolerances
                    else None,
                },
                "model_used": self.model.to_dict(),
                "options": {
                    "filter": {
                        k: (list(v) if isinstance(v, tuple) else v)
                        for k, v in vars(self.options.filter).items()
                    },
                    "states": list(self.record.layout.names),
                },
                "versions": {"navhealth": __version__, "algorithm": ALGORITHM_VERSION},
            }
        )

    def summary(self) -> dict[str, Any]:
        """Flight-level summary: the worst state and the units that are not serviceable."""
        states = {k: v["state"] for k, v in self.sensors.items()}
        worst = max(states.values(), key=lambda st: ("serviceable", "degraded", "failed").index(st))
        return {
            "state": worst,
            "failed": sorted(k for k, v in states.items() if v == "failed"),
            "degraded": sorted(k for k, v in states.items() if v == "degraded"),
            "glitches": len(self.glitches),
        }

    def trajectory_rows(self) -> tuple[list[str], np.ndarray]:
        """Smoothed and filtered solution per GNSS epoch (DESIGN section 7 ``--trajectory``)."""
        rec, sm = self.record, self.smoothed
        sel = np.isfinite(rec.t_meas[:, 0])
        cols = list(TRUTH_COLUMNS[:10])  # t and the navigation part of truth.csv (DESIGN 4)

        def block(nav: np.ndarray) -> np.ndarray:
            eul = np.degrees(quat_to_euler(nav[:, 6:10]))
            eul[:, 2] = np.mod(eul[:, 2], 360.0)
            return np.column_stack(
                [np.degrees(nav[:, 0]), np.degrees(nav[:, 1]), nav[:, 2], nav[:, 3:6], eul]
            )

        data = np.column_stack([rec.t[sel], block(sm.nav[sel]), block(rec.nav[sel])])
        return cols + [c + "_f" for c in cols[1:]], data


def source_notes(m: Manifest) -> list[str]:
    """What the analysis took from where: the reader's notes, or the manifest's GNSS geometry.

    A foreign log's reader lists where it found the lever arm and latency (autopilot
    parameters, or their absence); a v1 log's come from ``manifest.json``.
    """
    notes = m.extra.get("source_notes")
    if isinstance(notes, list) and notes:
        return [str(n) for n in notes]
    return [
        f"gnss.lever_arm_m = {[float(a) for a in m.lever_arm_m]} m (body FRD) and "
        f"gnss.latency_s = {float(m.gnss_latency_s):g} s from manifest.json"
    ]


def _prior_sigma(model: SensorModel, name: str) -> float:
    """Prior standard deviation of a sensor's bias state, turn-on part included.

    The filter starts the state at this sigma (``run_forward``). Its model lets the turn-on
    part decay; keeping it all flight only widens the envelope, and a constant turn-on bias
    (as simulated) does stay in the truth's prior.
    """
    axis = model.axis(name)
    return math.hypot(axis.bias_sigma, axis.turn_on_bias_sigma or 0.0)


def _sensor_entry(
    ser: SensorSeries, dec: UnitDecision, tol: dict[str, float], bias_mean: float
) -> dict[str, Any]:
    return {
        "state": dec.state,
        "beta_S_max": ser.beta_s_max,
        "beta_S_mean": ser.beta_s_mean,
        "F_S_max": ser.F_s_max,
        "first_violation_s": dec.first_violation_s,
        "onset_s": dec.onset_s,
        "bias_mean": bias_mean,
        "testable_fraction": ser.testable_fraction,
        "exceedance_s": dec.exceedance,
        "affected_by": dec.affected_by,
        "secondary_to": dec.secondary_to,
        "fault": dec.fault,
        "ambiguous": dec.ambiguous,
        "tolerances": {"F_S_failed": tol["failed"], "F_S_degraded": tol["degraded"]},
        "evidence": dec.evidence,
    }


def _gnss_fault(
    units: dict[str, UnitDecision], h: FaultHypothesis, secondary_to: str | None, model: SensorModel
) -> None:
    """The GNSS failed by its channels' disagreement (a velocity bias or position drift that
    explains the flight better than any IMU fault), whatever its channels' own tests said."""
    g = units.setdefault("gnss", UnitDecision(unit="gnss"))
    g.evidence.append(
        {"note": f"GNSS {h.channel} channels in error: explains the flight better than any "
         "IMU fault", "loglik_gain": h.loglik_gain, "previous_state": g.state}
    )  # fmt: skip
    g.state = "failed"
    g.onset_s = h.onset_s if g.onset_s is None else min(g.onset_s, h.onset_s)
    g.fault = h.to_json(model)
    g.secondary_to = secondary_to


def identify_sensors(
    log: FlightLog,
    rec: ForwardRecord,
    sm: SmoothedFlight,
    decisions: dict[str, UnitDecision],
    model: SensorModel,
) -> dict[str, tuple[dict[str, Any] | None, dict[str, Any] | None, str | None]]:
    """Gauss-Markov identification of each sensor from its smoothed estimate (ALGORITHMS 6.2).

    Uses the stretch where the state is observable (smoothed variance at most
    ``OBSERVABLE_RATIO`` of the prior) and not diagnosed failed. ALGORITHMS 6.2 suggests 0.25;
    on the 1 h maneuvering profile a mid-grade horizontal gyro's smoothed variance stays near
    0.4 sigma^2 all flight, so 0.25 would never identify a gyro; 0.5 keeps the records usable
    and the sigma correction of step 7 (mean smoothed variance) accounts for the rest.

    Returns per sensor the report's ``identified`` block (or None), the ACF summary for
    pooling over flights, and the reason when not identified.
    """
    from navhealth.identification import identify

    dt = float(np.median(np.diff(rec.t))) if rec.n_epochs > 1 else rec.options.filter_dt
    # after a failure the model is wrong for every coupled state: identify on what came before
    # the earliest sign of it (the backward span opens before the causal onset)
    starts = [
        min(d.onset_s, (d.violation_span_s or (d.onset_s,))[0])
        for d in decisions.values()
        if d.state == "failed" and d.onset_s is not None
    ]
    t_fail = min(starts) if starts else None
    out: dict[str, tuple[dict[str, Any] | None, dict[str, Any] | None, str | None]] = {}
    lags = sm.error_lags
    for s, name in enumerate(SENSORS):
        axis = model.axis(name)
        k = I_SENSORS + s
        P = np.asarray(sm.P_smooth_diag[:, k], dtype=float)
        mask = P <= OBSERVABLE_RATIO * axis.bias_sigma**2
        if t_fail is not None:
            mask &= rec.t < t_fail
        # The smoothed estimate misses P_kk|E of the variance, and that missing part stays
        # correlated: add it back at every lag, not only at lag 0, or a weakly observable
        # state reads a far too fast decay. The smoother's own lag covariance of its error
        # is the exact correction; the prior tau is the fallback (docs/validation.md).
        r_e = None
        if lags is not None and k in lags.states and mask.any():
            r_e = lags.acf(int(np.flatnonzero(lags.states == k)[0]), mask)
            if not (np.isfinite(r_e[0]) and r_e[0] > 0):
                r_e = None
        ident, acf = identify(
            sm.est[:, s], dt, tau_prior_s=axis.tau_s, mask=mask, smoothing_var=P,
            sigma_prior=axis.bias_sigma, smoothing_error_tau_s=axis.tau_s, smoothing_acf=r_e,
            skip_lags_s=TAIL_SKIP_FRAC * axis.tau_s if r_e is not None else 0.0,
        )  # fmt: skip
        out[name] = (ident.to_json(), acf.to_json() if acf is not None else None, ident.reason)
    return out


Progress = Callable[[str, float], None]


def _no_progress(stage: str, fraction: float) -> None:
    return None


def analyze_flight(
    log: FlightLog,
    model: SensorModel,
    options: CycleOptions | None = None,
    *,
    progress: Progress = _no_progress,
    calibrations: CalibrationCache | None = None,
    earlier_models: Sequence[SensorModel] = (),
) -> Report:
    """Run the unified cycle on one validated flight log.

    Parameters
    ----------
    log : FlightLog
        The flight.
    model : SensorModel
        Sensor model the filter assumes.
    options : CycleOptions, optional
        Filter and diagnosis settings.
    progress : callable, optional
        ``progress(stage, fraction)`` is called as the cycle advances (fraction in 0..1 of the
        whole cycle; stages ``forward``, ``smoothing``, ``diagnosis``, ``done``).
    calibrations : CalibrationCache, optional
        Tolerances calibrated on demand for a model and flight profile; the flight's profile
        is checked against every candidate's record (:func:`tolerances_for`), and a flight
        judged with tolerances not calibrated for it carries ``warnings`` in its report.
    earlier_models : sequence of SensorModel, optional
        Models the flight's unit was judged under before ``model``, newest first: until
        ``model`` has a calibration for this profile, the flight is judged under the last of
        them that has one (a tuned model under its prior's), and the report says so.

    Returns
    -------
    Report
    """
    options = options or CycleOptions()
    progress("forward", 0.0)
    rec = run_forward(log, model, options.filter)
    progress("smoothing", 0.4)
    # the sensor biases' smoothing-error lag covariance feeds their identification (step 7)
    sm = smooth(rec, error_lag_states=range(I_SENSORS, I_SENSORS + len(SENSORS)))
    progress("diagnosis", 0.8)
    channels: dict[str, Any] = {}
    glitches: list[dict[str, Any]] = []
    channel_states: dict[str, Any] = {}
    hours = log.duration_s / 3600.0
    for j, name in enumerate(CHANNELS):
        st = channel_statistics(
            rec.t, rec.beta[:, j], N=options.window, rule=options.tolerance_rule
        )
        if st is None:
            continue
        cs = channel_state(
            rec.beta[:, j],
            rec.t,
            n_glitches=len(st.glitches),
            hours=hours,
            rule=options.tolerance_rule,
        )
        channel_states[name] = cs
        channels[name] = dict(
            st.to_json(), state=cs.state, first_violation_s=cs.first_violation_s, onset_s=cs.onset_s
        )
        glitches += [dict(g, channel=name) for g in st.glitches]
    glitches.sort(key=lambda g: g["t_s"])

    # backward per-sensor statistics and decisions
    profile = FlightProfile.of_log(log)
    tolerances = tolerances_for(model, profile, calibrations, earlier_models)
    window_s, step_s = tolerances["window_s"], tolerances["step_s"]
    series = {
        name: sensor_series(sm.t, sm.beta_s[:, I_SENSORS + s], window_s=window_s, step_s=step_s)
        for s, name in enumerate(SENSORS)
    }
    thresholds = {k: tolerances["sensors"][k] for k in SENSORS}
    decisions = {
        name: sensor_state(name, series[name], thresholds[name], step_s) for name in SENSORS
    }
    # every sensor out of tolerance gets its fault hypothesis; the others are re-tested with
    # each accepted fault modelled (ALGORITHMS 7, issue 14)
    iso = isolate_faults(
        log, model, options.filter, series, thresholds, window_s=window_s, step_s=step_s
    )
    if iso.faults:
        apply_isolation(decisions, iso, thresholds, model, step_s=step_s)
    else:  # no hypothesis could be filtered: rank by the statistics alone
        decisions = sensor_decisions(series, thresholds, step_s=step_s)
    corrections = {
        name: correction_cusum(
            rec.t,
            rec.x[:, I_SENSORS + s],
            rec.P_prior_sensor_diag[:, s] - rec.P_diag[:, I_SENSORS + s],
        )
        for s, name in enumerate(SENSORS)
        if decisions[name].state != "serviceable"
    }
    # the slowly observable faults (gyros) show in the running estimate before any correction
    estimates = {
        name: estimate_envelope(
            rec.t,
            rec.est[:, s],
            rec.P_diag[:, I_SENSORS + s],
            sigma=_prior_sigma(model, name),
            tau_s=model.axis(name).tau_s,
        )
        for s, name in enumerate(SENSORS)
        if decisions[name].state != "serviceable"
    }
    refine_onsets(
        decisions, channel_states, window_s=window_s, corrections=corrections, estimates=estimates
    )
    blamed = attribute_to_aiding(decisions, glitches, hours=hours, window_s=window_s)
    units = aiding_decisions(channel_states, decisions, aiding_blamed=blamed)
    aiding = iso.aiding_fault()
    if aiding is not None:
        _gnss_fault(units, *aiding, model)
    sensors: dict[str, Any] = {
        name: _sensor_entry(
            series[name], decisions[name], thresholds[name], float(np.mean(sm.est[:, s]))
        )
        for s, name in enumerate(SENSORS)
    }
    for name, dec in units.items():
        sensors[name] = {
            "state": dec.state,
            "first_violation_s": dec.first_violation_s,
            "onset_s": dec.onset_s,
            "evidence": dec.evidence,
        }
        if name == "gnss":
            sensors[name]["fault"] = dec.fault
            sensors[name]["secondary_to"] = dec.secondary_to
    progress("identification", 0.9)
    identified = identify_sensors(log, rec, sm, decisions, model)
    for name, (ident, acf, reason) in identified.items():
        sensors[name]["identified"] = ident
        if reason:
            sensors[name]["identified_reason"] = reason
        if acf is not None:
            sensors[name]["acf"] = acf
    insufficient = mark_insufficient(
        sensors,
        channels,
        imu_axes=SENSORS,
        window_s=window_s,
        N=options.window,
        duration_s=log.duration_s,
    )
    m = log.manifest
    advice = advisories({**decisions, **units}, imu_serial=m.imu_serial, gnss_serial=m.gnss_serial)
    progress("done", 1.0)
    return Report(
        log=log,
        model=model,
        record=rec,
        smoothed=sm,
        channels=channels,
        sensors=sensors,
        glitches=glitches,
        advisories=advice,
        tolerances=tolerances,
        options=options,
        insufficient=insufficient,
        profile=profile,
    )


def jsonable(obj: Any) -> Any:
    """A copy of ``obj`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj
