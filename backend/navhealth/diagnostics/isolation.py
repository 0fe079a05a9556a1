"""Isolation between coupled sensors by competing fault hypotheses (innovation likelihood).

When several sensors are out of tolerance, the smoother residuals alone cannot always say
which one failed: on a short or straight flight an accelerometer bias and a tilt driven by the
coupled horizontal gyro (accel_x <-> gyro_y, accel_y <-> gyro_x) leave nearly equal beta_S.
The forward innovations can: for each candidate sensor its fault hypothesis is estimated
(:mod:`hypotheses`: kind, onset, free magnitude), the flight is re-filtered conditioned on it,
and the gain in the innovations' Gaussian log-likelihood over the current model is measured
(a GLR). The hypothesis that explains the data best is the failed sensor; the others are then
re-tested with its fault modelled (:func:`isolate_faults`), which finds a second fault in its
own right (``secondary_to``) and clears the sensors that were only smeared (``affected_by``).

In the conditioned flight the faulty sensor's state keeps sigma x WIDEN and tau = TAU_FAULT_S:
no longer the fault's size (the fitted signal is removed from the output), but room for the
residual of the fit (a few sigma) over a flight. Before the free-magnitude hypotheses the same
widened state *was* the hypothesis, which could not follow a 2000-sigma step
(``gyro_x:step:500:2000sigma`` was blamed on accel_x). :func:`likelihood_gains` keeps that
fixed-width ranking for callers without the re-test.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from navhealth.estimation import FilterOptions, ForwardRecord, run_forward, smooth
from navhealth.flightlog.log import FlightLog
from navhealth.sensor_model import SENSORS, SensorModel

from .decision import STATES, UnitDecision, sensor_state
from .gnss_hypotheses import GNSS_KINDS, gnss_drift, gnss_hypothesis
from .hypotheses import FaultHypothesis, estimate_hypothesis, refine_onset
from .sensors import SensorSeries, sensor_series

#: the candidate sensor's error may grow to this multiple of its model sigma
WIDEN = 30.0
#: ... and persist (nearly constant)
TAU_FAULT_S = 1e5
#: top-two log-likelihood gains closer than this make the isolation ambiguous (ratio e^5)
AMBIGUOUS_LOGLIK = 5.0
#: a later fault needs its hypothesis to gain this much log-likelihood with the earlier ones
#: modelled. Set on seed 33 (20-min flights): the 20-sigma gyro_z step of a double fault gains
#: 227, the sensors only smeared by a fault already modelled 15-40; provisional until the
#: fault-class study (issue 14 item 5) sets it from its false-secondary rate
SECONDARY_MIN_GAIN = 50.0
#: at most this many faults are isolated on one flight (each costs a re-test)
MAX_FAULTS = 3


def innovation_loglik(rec: ForwardRecord) -> float:
    """Gaussian log-likelihood of the recorded GNSS innovations, -1/2 sum(ln alpha + beta).

    Innovations the filter rejected (robust weight 0, the ``reject`` mode) are left out: the
    run's likelihood is that of the observations it used.
    """
    ok = (rec.used[:, :6] == 1) & (rec.weight[:, :6] > 0)
    alpha = rec.alpha[:, :6][ok]
    nu = rec.nu[:, :6][ok]
    return float(-0.5 * np.sum(np.log(alpha) + nu**2 / alpha))


def fault_model(model: SensorModel, sensor: str) -> SensorModel:
    """``model`` with one sensor allowed a large, persistent error."""
    data = model.to_dict()
    kind, axis = sensor.split("_")
    data[kind][axis]["bias_sigma"] *= WIDEN
    data[kind][axis]["tau_s"] = TAU_FAULT_S
    data.pop("tolerances", None)
    return SensorModel.model_validate(data)


def likelihood_gains(
    log: FlightLog,
    model: SensorModel,
    options: FilterOptions,
    candidates: Sequence[str],
) -> dict[str, float]:
    """Log-likelihood gain of each candidate's fault hypothesis over the nominal model.

    The likelihood uses the nominal innovation variances, so the robust weighting of the
    analysis (kept, so that the hypothesis runs track as the analysis did) does not enter it.
    A hypothesis whose filter diverges scores -inf; when the nominal run itself diverges no
    ranking is possible and the result is empty.
    """
    opts = replace(options, keep_covariance=False)
    try:
        base = innovation_loglik(run_forward(log, model, opts))
    except ValueError:
        return {}
    out: dict[str, float] = {}
    for s in candidates:
        try:
            out[s] = innovation_loglik(run_forward(log, fault_model(model, s), opts)) - base
        except ValueError:
            out[s] = -math.inf
    return out


def _hit(
    series: dict[str, SensorSeries], thresholds: dict[str, dict[str, float]]
) -> dict[str, str]:
    """Sensors whose F_S crosses a threshold, with the worst level crossed."""
    out: dict[str, str] = {}
    for name, ser in series.items():
        F = ser.F_s[np.isfinite(ser.F_s)]
        if F.size == 0:
            continue
        for level in ("failed", "degraded"):
            if np.max(F) > thresholds[name][level]:
                out[name] = level
                break
    return out


@dataclass
class Isolation:
    """The faults found one after another, and what each re-test left out of tolerance.

    ``faults`` holds the accepted hypotheses in order (the first is the primary);
    ``series[k]`` are every sensor's statistics with faults ``0..k`` accounted for;
    ``cleared_by[s]`` names the fault whose modelling brought sensor ``s`` back in tolerance;
    ``scores[k]`` are the candidates' likelihood gains at step k.
    """

    faults: list[FaultHypothesis] = field(default_factory=list)
    series: list[dict[str, SensorSeries]] = field(default_factory=list)
    cleared_by: dict[str, str] = field(default_factory=dict)
    scores: list[dict[str, float]] = field(default_factory=list)
    #: sensors still out of tolerance whose own hypothesis gained too little (their gains)
    unexplained: dict[str, float] = field(default_factory=dict)

    def aiding_fault(self) -> tuple[FaultHypothesis, str | None] | None:
        """The GNSS fault found, with the primary it is secondary to (None when it is one)."""
        for k, h in enumerate(self.faults):
            if h.sensor == "gnss":
                return h, (self.faults[0].sensor if k > 0 else None)
        return None


def isolate_faults(
    log: FlightLog,
    model: SensorModel,
    options: FilterOptions,
    series: dict[str, SensorSeries],
    thresholds: dict[str, dict[str, float]],
    *,
    window_s: float,
    step_s: float,
    max_faults: int = MAX_FAULTS,
    gnss: bool = True,
) -> Isolation:
    """Find the faults one by one, each re-testing the others with the previous ones modelled.

    Every sensor out of tolerance is a candidate: its fault hypothesis is estimated
    (:func:`hypotheses.estimate_hypothesis`: kind, onset, free magnitude) and scored by its
    innovation log-likelihood gain over the current flight and model (the GLR). The best is
    accepted, and the flight conditioned on it (the fitted fault removed from the output, the
    sensor's state kept wide for the residual) is smoothed again: every other sensor is
    re-tested on those statistics against the same thresholds. The ones back in tolerance are
    cleared by that fault; the ones still out are candidates of the next step, until none is
    left or ``max_faults`` are accepted. A candidate whose hypothesis run diverges scores
    -inf; when the current flight's own run diverges, the search stops.

    With ``gnss``, the GNSS is a candidate too when its position and velocity channels
    disagree (:func:`gnss_hypotheses.gnss_drift`): the better of a velocity bias and a
    position drift competes with the IMU sensors' hypotheses, and needs a gain of
    ``SECONDARY_MIN_GAIN`` even as the primary (it has no F_S of its own out of tolerance).
    """
    iso = Isolation()
    cur_log, cur_model = log, model
    current = series
    opts = replace(options, keep_covariance=False)
    # a later step's candidates were out of tolerance to begin with: a violation that only
    # appears once a fault is modelled is that model's residual, not a fault of its own
    first_hit = set(_hit(series, thresholds))
    # the GNSS channels disagreeing with each other: a GNSS candidate at every step
    drift = gnss_drift(log) if gnss else None
    while len(iso.faults) < max_faults:
        done = {f.sensor for f in iso.faults}
        hit = [s for s in _hit(current, thresholds) if s not in done and s in first_hit]
        with_gnss = drift is not None and "gnss" not in done
        if not hit and not with_gnss:
            break
        try:
            base = innovation_loglik(run_forward(cur_log, cur_model, opts))
        except ValueError:
            break
        hyps: dict[str, FaultHypothesis] = {}
        scores: dict[str, float] = {}
        for s in hit:
            try:
                h = estimate_hypothesis(
                    cur_log, cur_model, opts, s, widen=WIDEN, tau_fault_s=TAU_FAULT_S,
                    base_loglik=base, loglik=innovation_loglik,
                )  # fmt: skip
            except ValueError:
                scores[s] = -math.inf
                continue
            hyps[s], scores[s] = h, h.loglik_gain
        if with_gnss:
            assert drift is not None
            for kind in GNSS_KINDS:
                try:
                    h = gnss_hypothesis(
                        cur_log, cur_model, opts, drift, kind, base_loglik=base,
                        loglik=innovation_loglik,
                    )  # fmt: skip
                except ValueError:
                    continue
                if "gnss" not in hyps or h.loglik_gain > scores["gnss"]:
                    if "gnss" in hyps:
                        h.runner_up_gain = scores["gnss"]
                    hyps["gnss"], scores["gnss"] = h, h.loglik_gain
                else:
                    hyps["gnss"].runner_up_gain = h.loglik_gain
        iso.scores.append(scores)
        if not hyps:
            break
        best = max(hyps, key=lambda s: scores[s])
        if best == "gnss" and scores[best] < SECONDARY_MIN_GAIN:
            drift = None  # the channels' disagreement explains too little: not a GNSS fault
            if len(hyps) == 1:
                break
            best = max((s for s in hyps if s != "gnss"), key=lambda s: scores[s])
        if iso.faults and scores[best] < SECONDARY_MIN_GAIN:
            # still out of tolerance, but no fault of their own explains it better than the
            # residual of the faults already modelled
            iso.unexplained = {s: scores[s] for s in hit}
            break
        h = refine_onset(
            hyps[best], cur_log, cur_model, opts, base_loglik=base, loglik=innovation_loglik
        )
        sm = smooth(h.record)
        nxt = {
            name: sensor_series(sm.t, sm.beta_s[:, 9 + k], window_s=window_s, step_s=step_s)
            for k, name in enumerate(SENSORS)
        }
        still = _hit(nxt, thresholds)
        for s in hit:
            if s != best and s not in still:
                iso.cleared_by.setdefault(s, best)
        iso.faults.append(h)
        iso.series.append(nxt)
        cur_log, cur_model, current = h.log, h.model, nxt
    return iso


def apply_isolation(
    decisions: dict[str, UnitDecision],
    iso: Isolation,
    thresholds: dict[str, dict[str, float]],
    model: SensorModel,
    *,
    step_s: float,
    ambiguous_gap: float = AMBIGUOUS_LOGLIK,
) -> None:
    """Turn the faults found by :func:`isolate_faults` into the sensors' decisions.

    The primary (the first fault) takes the worst state of the sensors out of tolerance (a
    coupled sensor may have crossed higher), ambiguous when the runner-up's likelihood gain
    is within ``ambiguous_gap``. Each later fault is failed or degraded in its own right by
    its statistics with the earlier faults modelled, ``secondary_to`` the primary. A sensor
    back in tolerance once a fault is modelled is serviceable, ``affected_by`` that fault; one
    still out when the search stopped is reported like a later fault. Every fault found
    carries its ``fault`` block; every candidate its likelihood gains in the evidence.
    """
    if not iso.faults:
        return
    primary = iso.faults[0].sensor
    hit = [d for d in decisions.values() if d.state != "serviceable"]
    worst = max((d.state for d in hit), key=STATES.index, default="failed")
    for step, scores in enumerate(iso.scores):
        for s, gain in scores.items():
            if s not in decisions:
                continue
            decisions[s].evidence.append(
                {"statistic": "fault-hypothesis log-likelihood gain", "value": gain, "step": step}
            )
    first = iso.scores[0]
    ranked = sorted(first.values(), reverse=True)
    if primary in decisions:
        p = decisions[primary]
        p.state = worst if p.state != "serviceable" else p.state
        if len(ranked) >= 2 and ranked[0] - ranked[1] < ambiguous_gap:
            runner = max((s for s in first if s != primary), key=lambda s: first[s])
            p.ambiguous = True
            if runner in decisions:
                decisions[runner].ambiguous = True
    for k, h in enumerate(iso.faults):
        if h.sensor not in decisions:  # the GNSS: see :meth:`Isolation.aiding_fault`
            continue
        if k > 0:
            _secondary(decisions, h.sensor, iso.series[k - 1][h.sensor], thresholds, step_s,
                       primary, [f.sensor for f in iso.faults[:k]])  # fmt: skip
        decisions[h.sensor].fault = h.to_json(model)
    found = {f.sensor for f in iso.faults}
    last = iso.series[-1]
    for d in hit:
        if d.unit in found:
            continue
        if d.unit in iso.cleared_by:
            by = iso.cleared_by[d.unit]
            d.evidence.append(
                {"note": f"explained by {by}: back in tolerance with its fault modelled",
                 "state": d.state}
            )  # fmt: skip
            d.state, d.affected_by = "serviceable", by
        elif d.unit in iso.unexplained:
            d.evidence.append(
                {"note": f"explained by {primary}: still out of tolerance with the faults found "
                 "modelled, but a fault of its own gains too little likelihood",
                 "state": d.state, "loglik_gain": iso.unexplained[d.unit],
                 "loglik_gain_needed": SECONDARY_MIN_GAIN}
            )  # fmt: skip
            d.state, d.affected_by = "serviceable", primary
        else:
            _secondary(decisions, d.unit, last[d.unit], thresholds, step_s, primary,
                       [f.sensor for f in iso.faults])  # fmt: skip


def _secondary(
    decisions: dict[str, UnitDecision],
    name: str,
    ser: SensorSeries,
    thresholds: dict[str, dict[str, float]],
    step_s: float,
    primary: str,
    modelled: list[str],
) -> None:
    """Replace a sensor's decision by its re-test's, a fault in its own right."""
    old = decisions[name]
    new = sensor_state(name, ser, thresholds[name], step_s)
    if new.state == "serviceable":  # cannot happen for a sensor still out; keep it safe
        new.state = old.state
    new.secondary_to = primary
    new.evidence = old.evidence + new.evidence
    new.evidence.append(
        {"note": f"still out of tolerance with the fault of {', '.join(modelled)} modelled",
         "state": new.state}
    )  # fmt: skip
    decisions[name] = new
