"""Fault hypotheses on one IMU axis: kind, onset and magnitude, and the flight conditioned on it.

A hypothesis says what the sensor's output error did: a bias ``step`` of free magnitude b
from t0, a ``ramp`` r (t - t0), a ``scale``-factor change k (the output times 1 + k from t0),
a ``stuck`` output (frozen from t0), or a ``noise`` increase by a factor. It is estimated from
the flight, not assumed:

* **stuck** and **noise** show in the raw output itself, whatever the coupling: a frozen
  output repeats one increment exactly (white noise never does, so a run of
  :data:`STUCK_MIN_S` of identical increments is the evidence), and a noisier one has a larger
  spread of second differences after the change than before (:func:`noise_change`).
* **step**, **ramp** and **scale** are fitted to the sensor's smoothed error estimate under a
  *tracking* model that lets that one state follow a change of any plausible size (bias sigma
  x :data:`TRACK_WIDEN`): a least-squares change-point fit of each shape over every onset
  (:func:`fit_change`, :func:`fit_scale`), the smallest residual choosing the shape. A scale
  change's error is c y(t) after t0, ``y`` the measured output averaged over the filter
  intervals (:func:`output_rate`) and ``c = k / (1 + k)`` (the output is (1 + k) times the
  true signal): linear in c once t0 is fixed, like the other two. An accelerometer's output
  holds gravity, so on the vertical axis a scale change looks mostly like a bias step (the
  manoeuvres' load factor tells them apart), on the horizontal axes and the gyros it follows
  the manoeuvres. A scale change makes no error while the signal is near zero, so its onset
  is only known to within the quiet stretch before the first manoeuvre after it. The fitted
  signal is then removed from the recorded increments (:func:`correct_log`; a scale change:
  the increments after t0 divided by 1 + k) and the flight re-filtered with the sensor's
  state only moderately wide (``WIDEN`` of :mod:`isolation`, to absorb the residual of the
  fit); the residual estimate refines the magnitude (one Newton step of the fit, which is
  linear in the magnitude once the onset is fixed; for a scale change, whose residual that
  state follows only in part, a secant to the refit's fixed point, :func:`scale_magnitude`,
  from the likelier of the first fit and one on a wider tracking run,
  :data:`SCALE_TRACK_WIDEN`, and kept only when it raises the likelihood).

The fits and the raw-output tests, which run no filter, are in
:mod:`navhealth.diagnostics.fault_shapes`.

The re-filtered flight is the flight *conditioned on the hypothesis*: its innovation
log-likelihood against the current model's is the hypothesis's generalized likelihood ratio
(magnitude and onset at their estimates), and its smoother statistics re-test the other
sensors with this fault accounted for (:func:`isolation.isolate_faults`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navhealth.estimation import FilterOptions, ForwardRecord, SmoothedFlight, run_forward, smooth
from navhealth.flightlog.log import FlightLog
from navhealth.sensor_model import SENSORS, SensorModel

from .fault_shapes import (
    CHANGE_KINDS,
    NOISE_FACTOR,
    axis_increments,
    correct_log,
    fault_profile,
    fit_change,
    fit_kind,
    fit_scale,
    noise_change,
    output_rate,
    stuck_onset,
)

FloatArray = NDArray[np.float64]

#: the tracking model's bias sigma, in multiples of the model's, for a step or ramp of free
#: magnitude. With tau = TAU_TRACK_S its random walk lets the smoothed estimate follow a
#: 2000-sigma gyro step to within 6 sigma rms (seed 33; 30 sigma: 470 sigma rms, the estimate
#: lags the step by minutes) while a 20-sigma accelerometer step stays within 2 sigma rms.
TRACK_WIDEN = 1e3
#: a stuck output's error is the axis' signal change since the freeze: the hypothesis gives
#: the state the spread of the output about the frozen level before the freeze, at least
#: STUCK_WIDEN sigma (manoeuvres: about 1 g, 1e4 sigma of a mid-grade accelerometer), as a
#: random walk (tau TAU_TRACK_S). On seed 33 this tracks a stuck accel_x within 10 sigma rms
#: (1e3: 1700 sigma rms, it cannot follow a turn); a Gauss-Markov state with the motion's
#: correlation time (10 s) lowered the likelihood of a stuck gyro_z by 4e6 instead
STUCK_WIDEN = 1e4
#: correlation time of the tracking models [s]: longer than any flight (a persistent fault)
TAU_TRACK_S = 1e5
#: refits of a step or ramp on the flight corrected by the previous fit (at most)
REFINE_ITERATIONS = 3
#: the onset's likelihood search: this far before the change-point fit, on this grid [s]
ONSET_SEARCH_S = 30.0
ONSET_STEP_S = 2.0
#: secant steps on a scale change's magnitude at a fixed onset (at most), and their tolerance
#: (relative change of k): the conditioned run's state (WIDEN sigmas) follows only part of a
#: residual that varies with the manoeuvres, so one refit recovers about a third of the
#: residual's k (seed 33, gyro_z 1 %: 0.0085 -> 0.0089 against 0.01); the refit is linear in
#: k, so a secant on (refit - k) finds the fixed point
SCALE_SECANT_STEPS = 4
SCALE_SECANT_RTOL = 1e-3
#: once the shapes' competition chose a scale change, a second first magnitude comes from a
#: tracking run this wide (bias sigma multiples, tau TAU_TRACK_S), the likelier of the two
#: starting the refits: a large scale change's error follows the manoeuvres, which the
#: TRACK_WIDEN state follows only in part. gyro_z +1 % (seed 35): k 0.0022 from TRACK_WIDEN,
#: 0.0096 from 1e4 (seed 33: 0.0079 and 0.0096); the secant from 0.0022 went astray (-0.0027,
#: a likelihood loss of 2744 where k = 0.01 gains 5810). For 500 ppm on gyro_z (seed 33) the
#: wide run alone was too noisy: accel_y and gyro_y were blamed
SCALE_TRACK_WIDEN = 1e4

_UNITS = {
    ("accel", "step"): "m/s^2",
    ("gyro", "step"): "rad/s",
    ("accel", "ramp"): "m/s^3",
    ("gyro", "ramp"): "rad/s^2",
    ("accel", "stuck"): "m/s^2",
    ("gyro", "stuck"): "rad/s",
    ("accel", "noise"): "1",
    ("gyro", "noise"): "1",
    ("accel", "scale"): "1",
    ("gyro", "scale"): "1",
    ("gnss", "step"): "m/s",
    ("gnss", "ramp"): "m/s",
}


@dataclass
class FaultHypothesis:
    """One sensor's estimated fault and the flight filtered under it."""

    sensor: str
    kind: str  #: step, ramp, scale, stuck or noise
    onset_s: float
    #: SI (see :attr:`unit`); a stuck output's frozen rate; a noise factor; a scale change's
    #: fraction k (output = (1 + k) x signal)
    magnitude: float
    log: FlightLog  #: the flight with the fault's signal removed (as recorded for stuck, noise)
    model: SensorModel  #: the model that flight is filtered with
    record: ForwardRecord
    loglik_gain: float = 0.0  #: innovation log-likelihood over the current model's
    channel: str | None = None  #: GNSS: ``velocity`` or ``position``
    vector: list[float] | None = None  #: GNSS: the NED bias [m/s] or drift rate [m/s]
    #: GNSS: the other kind's (position drift against velocity bias) likelihood gain
    runner_up_gain: float | None = None

    @property
    def unit(self) -> str:
        """SI unit of :attr:`magnitude`."""
        return _UNITS[(self.sensor.split("_")[0], self.kind)]

    def magnitude_sigma(self, model: SensorModel) -> float | None:
        """Magnitude in the nominal model's bias sigmas (IMU step and stuck), else None."""
        if self.kind not in ("step", "stuck") or self.sensor not in SENSORS:
            return None
        return self.magnitude / model.axis(self.sensor).bias_sigma

    def to_json(self, model: SensorModel) -> dict[str, Any]:
        """The report's ``fault`` block (docs/report-v1.md)."""
        out: dict[str, Any] = {
            "kind": self.kind,
            "magnitude": self.magnitude,
            "unit": self.unit,
            "onset_s": self.onset_s,
        }
        sig = self.magnitude_sigma(model)
        if sig is not None:
            out["magnitude_sigma"] = sig
        if self.kind == "scale":
            out["magnitude_ppm"] = self.magnitude / PPM
            out["recalibrate_max_ppm"] = scale_recalibrate_max(model, self.sensor) / PPM
        if self.channel is not None:
            out["channel"] = self.channel
            out["vector_ned"] = self.vector
            if self.runner_up_gain is not None:
                # the two GNSS kinds differ mainly by the jump at the onset
                out["other_kind_loglik_gain"] = self.runner_up_gain
        out["loglik_gain"] = self.loglik_gain
        return out


#: one part per million
PPM = 1e-6
#: a scale-factor change up to this fraction is a calibration matter when the model states no
#: scale-factor sigma: 1000 ppm, the upper end of the scale-factor stability tactical and
#: mid-grade IMUs are specified for (100-1000 ppm); larger changes call for replacement
SCALE_RECALIBRATE_MAX = 1000 * PPM
#: ... and this many of the model's scale-factor sigmas when it states one
SCALE_RECALIBRATE_SIGMAS = 3.0


def scale_recalibrate_max(model: SensorModel, sensor: str) -> float:
    """Largest scale-factor change (fraction) that recalibration is advised for.

    :data:`SCALE_RECALIBRATE_SIGMAS` x the axis' ``scale_factor_sigma`` when the model has one,
    else :data:`SCALE_RECALIBRATE_MAX`.
    """
    sf = model.axis(sensor).scale_factor_sigma
    return SCALE_RECALIBRATE_SIGMAS * sf if sf else SCALE_RECALIBRATE_MAX


def widened(model: SensorModel, sensor: str, factor: float, tau_s: float) -> SensorModel:
    """``model`` with one sensor's bias sigma times ``factor`` and correlation time ``tau_s``."""
    data = model.to_dict()
    kind, axis = sensor.split("_")
    data[kind][axis]["bias_sigma"] *= factor
    data[kind][axis]["tau_s"] = tau_s
    data.pop("tolerances", None)
    return SensorModel.model_validate(data)


def noisier(model: SensorModel, sensor: str, factor: float) -> SensorModel:
    """``model`` with one sensor's noise density times ``factor``."""
    data = model.to_dict()
    kind, axis = sensor.split("_")
    data[kind][axis]["noise_density"] *= factor
    data.pop("tolerances", None)
    return SensorModel.model_validate(data)


def _scale_refit(
    log: FlightLog, sensor: str, model: SensorModel, options: FilterOptions, t0: float, k: float
) -> float:
    """The scale change refitted at onset ``t0`` on the flight corrected by ``k``."""
    s = SENSORS.index(sensor)
    sm = smooth(run_forward(correct_log(log, sensor, "scale", t0, k), model, options))
    x = output_rate(log, sensor, sm.t, options.filter_dt)
    total = fault_profile(sm.t, "scale", t0, k, x) + sm.est[:, s]
    return fit_scale(sm.t, total, x, onset_s=t0)[1]


def scale_magnitude(
    log: FlightLog, sensor: str, model: SensorModel, options: FilterOptions, t0: float, k: float
) -> float:
    """Fixed point of the scale refit at onset ``t0`` by secant steps from ``k``.

    ``g(k) = refit(k) - k`` is linear in k (the filter is linear in the output's error), and
    its root is the k whose removal leaves nothing of the shape to refit. At most
    :data:`SCALE_SECANT_STEPS` steps; the magnitude is kept when a step is not finite.
    """
    k0, g0 = k, _scale_refit(log, sensor, model, options, t0, k) - k
    k1 = k0 + g0
    for _ in range(SCALE_SECANT_STEPS):
        if not (math.isfinite(k1) and k1 > -1.0):
            return k0
        if abs(k1 - k0) <= SCALE_SECANT_RTOL * abs(k1):
            return k1
        g1 = _scale_refit(log, sensor, model, options, t0, k1) - k1
        if g1 == g0:
            return k1
        k0, g0, k1 = k1, g1, k1 - g1 * (k1 - k0) / (g1 - g0)
    return k1 if math.isfinite(k1) and k1 > -1.0 else k0


def _track(
    log: FlightLog, model: SensorModel, options: FilterOptions, sensor: str, factor: float
) -> tuple[ForwardRecord, SmoothedFlight]:
    rec = run_forward(log, widened(model, sensor, factor, TAU_TRACK_S), options)
    return rec, smooth(rec)


def estimate_hypothesis(
    log: FlightLog,
    model: SensorModel,
    options: FilterOptions,
    sensor: str,
    *,
    widen: float,
    tau_fault_s: float,
    base_loglik: float,
    loglik: Any,
) -> FaultHypothesis:
    """Estimate one sensor's fault hypothesis on ``log`` (whose model is ``model``).

    ``widen`` and ``tau_fault_s`` set the state the hypothesis run keeps for the residual of
    the fitted fault; ``loglik(record)`` is the innovation log-likelihood and ``base_loglik``
    its value on the current flight and model, so that ``loglik_gain`` is the GLR.
    Raises ValueError when a filter diverges.
    """
    s = SENSORS.index(sensor)
    opts = replace(options, keep_covariance=False)
    frozen = stuck_onset(log, sensor)
    if frozen is not None:
        y = axis_increments(log, sensor)
        t = log.imu.t
        dt = float(np.median(np.diff(t)))
        level = float(y[min(int(np.searchsorted(t, frozen)), len(y) - 1)]) / dt
        # the frozen output's error is the axis' signal change since the freeze: its scale is
        # the spread of the output about the frozen level before it
        spread = (
            float(np.sqrt(np.mean((y[t < frozen] / dt - level) ** 2))) if frozen > t[0] else 0.0
        )
        sig = model.axis(sensor).bias_sigma
        hyp_model = widened(model, sensor, max(spread / sig, STUCK_WIDEN), TAU_TRACK_S)
        rec = run_forward(log, hyp_model, opts)
        return FaultHypothesis(
            sensor, "stuck", frozen, level, log, hyp_model, rec, loglik(rec) - base_loglik
        )
    noise = noise_change(log, sensor)
    if noise is not None and noise[1] > NOISE_FACTOR:
        hyp_model = noisier(model, sensor, noise[1])
        rec = run_forward(log, hyp_model, opts)
        return FaultHypothesis(
            sensor, "noise", noise[0], noise[1], log, hyp_model, rec, loglik(rec) - base_loglik
        )
    _, sm_t = _track(log, model, opts, sensor, TRACK_WIDEN)
    # the scale change's regressor: the recorded output (not the corrected one) on the epochs
    x = output_rate(log, sensor, sm_t.t, options.filter_dt)
    fits = {k: fit_kind(sm_t.t, sm_t.est[:, s], k, x) for k in CHANGE_KINDS}
    kind = min(fits, key=lambda k: fits[k][2])
    t0, mag, _ = fits[kind]
    # remove the fitted fault and keep a moderately wide state for the residual; the fitted
    # profile plus the residual's smoothed estimate is refitted (onset and magnitude) until
    # the onset moves by less than a second: a misplaced onset of a large fault leaves an
    # uncorrected stretch whose attitude or velocity error smears into the coupled sensors
    hyp_model = widened(model, sensor, widen, tau_fault_s)
    if kind == "scale":
        # the wider run follows a large change, the narrower one resolves a small one: the
        # flight corrected by each fit is filtered, and the likelier one starts the refits
        _, sm_w = _track(log, model, opts, sensor, SCALE_TRACK_WIDEN)
        wide = fit_scale(
            sm_w.t, sm_w.est[:, s], output_rate(log, sensor, sm_w.t, options.filter_dt)
        )
        t0, mag = max(
            ((t0, mag), (wide[0], wide[1])),
            key=lambda c: loglik(
                run_forward(correct_log(log, sensor, "scale", c[0], c[1]), hyp_model, opts)
            ),
        )
    for _ in range(REFINE_ITERATIONS):
        fixed = correct_log(log, sensor, kind, t0, mag)
        rec = run_forward(fixed, hyp_model, opts)
        sm = smooth(rec)
        x = output_rate(log, sensor, sm.t, options.filter_dt)
        total = fault_profile(sm.t, kind, t0, mag, x) + sm.est[:, s]
        t1, mag1, _ = fit_kind(sm.t, total, kind, x)
        moved = abs(t1 - t0)
        t0, mag = t1, mag1
        if moved < 1.0:
            break
    fixed = correct_log(log, sensor, kind, t0, mag)
    rec = run_forward(fixed, hyp_model, opts)
    if kind == "scale":  # the refit's fixed point, kept only when the likelihood agrees
        k2 = scale_magnitude(log, sensor, hyp_model, opts, t0, mag)
        fixed2 = correct_log(log, sensor, kind, t0, k2)
        rec2 = run_forward(fixed2, hyp_model, opts)
        if loglik(rec2) > loglik(rec):
            mag, fixed, rec = k2, fixed2, rec2
    return FaultHypothesis(sensor, kind, t0, mag, fixed, hyp_model, rec, loglik(rec) - base_loglik)


def refine_onset(
    h: FaultHypothesis,
    log: FlightLog,
    model: SensorModel,
    options: FilterOptions,
    *,
    base_loglik: float,
    loglik: Any,
) -> FaultHypothesis:
    """Move a step, ramp or scale change's onset to the innovation likelihood's maximum near it.

    The change-point fit dates a gyro step late by up to tens of seconds (the smoothed
    estimate follows a slowly observed state with a lag), and the stretch left uncorrected
    between the true and the fitted onset leaves an attitude error that smears into the
    coupled sensors. The likelihood of the corrected flight is evaluated on a grid of
    :data:`ONSET_STEP_S` over [onset - ONSET_SEARCH_S, onset + ONSET_STEP_S * 4], the magnitude
    refitted at the best onset. ``log`` and ``model`` are the flight and model the
    hypothesis was estimated on.
    """
    if h.kind not in CHANGE_KINDS or h.sensor not in SENSORS:
        return h
    s = SENSORS.index(h.sensor)
    opts = replace(options, keep_covariance=False)
    best = (h.loglik_gain + base_loglik, h.onset_s)
    grid = h.onset_s + np.arange(-ONSET_SEARCH_S, 4.5 * ONSET_STEP_S, ONSET_STEP_S)
    for t0 in grid:
        if t0 <= float(log.imu.t[0]) or abs(t0 - h.onset_s) < 1e-9:
            continue
        try:
            ll = loglik(
                run_forward(correct_log(log, h.sensor, h.kind, t0, h.magnitude), h.model, opts)
            )
        except ValueError:
            continue
        if ll > best[0]:
            best = (ll, float(t0))
    if best[1] == h.onset_s:
        return h
    t0 = best[1]
    fixed = correct_log(log, h.sensor, h.kind, t0, h.magnitude)
    sm = smooth(run_forward(fixed, h.model, opts))
    if h.kind == "scale":  # the refit's fixed point at the new onset
        dmag = scale_magnitude(log, h.sensor, h.model, opts, t0, h.magnitude) - h.magnitude
    else:
        _, dmag, _ = fit_change(sm.t, sm.est[:, s], h.kind, onset_s=t0)
    mag = h.magnitude + (dmag if math.isfinite(dmag) and abs(dmag) < abs(h.magnitude) else 0.0)
    fixed = correct_log(log, h.sensor, h.kind, t0, mag)
    rec = run_forward(fixed, h.model, opts)
    return replace(h, onset_s=t0, magnitude=mag, log=fixed, record=rec,
                   loglik_gain=loglik(rec) - base_loglik)  # fmt: skip
