"""Flight-level decisions per unit and the maintenance advisories (ALGORITHMS 7).

Forward channels use the analytic laws of white innovations (non-overlapping windows,
consecutive-window persistence); sensors use the Monte-Carlo thresholds of their F_S maximum.
Isolation follows the combined criterion: one sensor out of tolerance -> that sensor; several
-> the one with the largest and most persistent exceedance, the others ``affected_by`` it,
``ambiguous`` when the runner-up is within a factor 1.5; forward channels failed with no
sensor out of tolerance -> the aiding source (GNSS, or baro for ``baro_alt``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from .advisories import advisories
from .channels import eta2, window_means
from .sensors import EnvelopeTest, SensorSeries, onset_time

__all__ = [
    "CAUSAL_NOTE",
    "STATES",
    "ChannelState",
    "UnitDecision",
    "advisories",
    "aiding_decisions",
    "attribute_to_aiding",
    "channel_state",
    "refine_onsets",
    "sensor_decisions",
    "sensor_state",
]

STATES = ("serviceable", "degraded", "failed")
#: the runner-up within this factor of the primary's exceedance makes the isolation ambiguous
AMBIGUITY_FACTOR = 1.5
#: evidence note of a sensor whose dates come from causal (forward) evidence
CAUSAL_NOTE = "dated by causal (forward) evidence"


@dataclass
class UnitDecision:
    """State of one unit (sensor axis, GNSS, baro) with its evidence.

    Two times date a violation. ``first_violation_s`` is when the evidence first actually
    exceeded a tolerance: the earliest causal alarm when there is one, else the backward
    statistic's first crossing (which can precede the fault: the smoother uses future data);
    never an estimate extrapolated back. ``onset_s`` is the estimate of when the fault began
    (a change point or a window start, resolution one filter epoch): it may precede
    ``first_violation_s``, never follow it.
    """

    unit: str
    state: str = "serviceable"
    first_violation_s: float | None = None
    onset_s: float | None = None
    affected_by: str | None = None
    #: a fault in its own right found with the primary's fault modelled: the primary
    secondary_to: str | None = None
    ambiguous: bool = False
    exceedance: float = 0.0  #: integrated ratio-to-threshold excess [s]
    violation_span_s: tuple[float, float] | None = None  #: the run above threshold holding the peak
    evidence: list[dict[str, Any]] = field(default_factory=list)
    #: the estimated fault (kind, magnitude, unit, onset_s), see :mod:`hypotheses`
    fault: dict[str, Any] | None = None


class ChannelState(NamedTuple):
    """Flight-level state of one forward channel (see :func:`channel_state`)."""

    state: str
    first_violation_s: float | None  #: end of the first window of the run out of tolerance
    onset_s: float | None  #: start of that window
    evidence: list[dict[str, Any]]


def _worst(a: str, b: str) -> str:
    return a if STATES.index(a) >= STATES.index(b) else b


def _earliest(a: float | None, b: float | None) -> float | None:
    """The earlier of two optional times (None when both are)."""
    return b if a is None else a if b is None else min(a, b)


def channel_state(
    beta: np.ndarray,
    t: np.ndarray,
    *,
    n_glitches: int,
    hours: float,
    rule: str = "3sigma",
    N: int = 30,
    k_failed: int = 4,
    k_degraded: int = 3,
) -> ChannelState:
    """Flight-level state of one forward channel, its first violation, onset and evidence.

    Non-overlapping windows of N updates; under H0 each window's F exceeds eta^2_N with
    probability p (5.6e-3 at N = 30) independently, so a run of k windows above it occurs
    about ``n_windows p^k`` times per hour. The unit budgets (ALGORITHMS 7) hold for the
    GNSS unit's six channels together: ``failed`` needs k_failed = 4 consecutive windows
    (1.2e-6 per channel-hour at 10 Hz), ``degraded`` k_degraded = 3 (2.1e-4 per channel-hour,
    1.3e-3 per unit-hour), or more glitches than chance allows (Poisson mean 3.6e-3 per
    channel-hour: more than 2 + hours).

    The first violation is the end of the run's first window (its F is known out of
    tolerance from then on); the onset is that window's start (ALGORITHMS 7). A state from
    the glitch count alone has neither.
    """
    ok = np.isfinite(beta)
    b, tb = beta[ok], t[ok]
    evidence: list[dict[str, Any]] = []
    state, onset, first = "serviceable", None, None
    for level, k in (("failed", k_failed), ("degraded", k_degraded)):
        F = window_means(b, N)
        tol = eta2(N, rule)
        over = F > tol
        run = 0
        for w, o in enumerate(over):
            run = run + 1 if o else 0
            if run >= k:
                start = w - k + 1
                onset = float(tb[start * N])
                first = float(tb[(start + 1) * N - 1])
                evidence.append(
                    {
                        "statistic": f"F(N={N})",
                        "value": float(F[start : w + 1].max()),
                        "tolerance": tol,
                        "t_s": onset,
                        "t_end_s": first,
                        "windows": k,
                    }
                )
                state = level
                break
        if state != "serviceable":
            break
    if n_glitches > 2 + hours and state == "serviceable":
        state = "degraded"
        evidence.append({"statistic": "glitches", "value": n_glitches, "tolerance": 2 + hours})
    return ChannelState(state, first, onset, evidence)


def _exceedance(series: SensorSeries, thr: float, step_s: float) -> float:
    F = series.F_s
    fin = np.isfinite(F)
    return float(np.sum(np.maximum(F[fin] / thr - 1.0, 0.0)) * step_s)


def sensor_state(
    name: str, ser: SensorSeries, thr: dict[str, float], step_s: float
) -> UnitDecision:
    """One sensor's state from its F_S against its thresholds, dated by the backward statistic.

    ``first_violation_s`` is the first F_S crossing of the worst level crossed, ``onset_s``
    the CUSUM change point before it, ``violation_span_s`` the run above it holding the peak.
    """
    dec = UnitDecision(unit=name)
    F = ser.F_s
    fin = np.isfinite(F)
    for level in ("failed", "degraded"):
        over = fin & (F > thr[level])
        if not over.any():
            continue
        i = int(np.argmax(over))
        dec.state = level
        dec.first_violation_s = float(ser.t_grid[i])
        dec.onset_s = onset_time(ser, dec.first_violation_s, allowance=0.5 * (1.0 + thr[level]))
        dec.exceedance = _exceedance(ser, thr[level], step_s)
        peak = int(np.nanargmax(np.where(fin, F, -np.inf)))
        lo = peak
        while lo > 0 and over[lo - 1]:
            lo -= 1
        hi = peak
        while hi + 1 < len(over) and over[hi + 1]:
            hi += 1
        dec.violation_span_s = (float(ser.t_grid[lo]), float(ser.t_grid[hi]))
        dec.evidence.append(
            {
                "statistic": "F_S",
                "value": float(np.nanmax(F)),
                "tolerance": thr[level],
                "t_s": float(ser.t_grid[i]),
                "level": level,
            }
        )
        break
    return dec


def sensor_decisions(
    series: dict[str, SensorSeries],
    thresholds: dict[str, dict[str, float]],
    *,
    step_s: float,
    rank: Callable[[list[str]], dict[str, float]] | None = None,
    ambiguous_gap: float = 5.0,
) -> dict[str, UnitDecision]:
    """Per-sensor states from F_S against calibrated thresholds, with isolation.

    With several sensors out of tolerance, ``rank(candidates)`` (when given) scores each
    candidate's fault hypothesis (e.g. :func:`isolation.likelihood_gains`): the best score is
    the failed sensor, ambiguous when the runner-up is within ``ambiguous_gap``. Without it,
    the largest and most persistent exceedance wins (ambiguous within a factor 1.5).

    Each sensor out of tolerance is dated by its backward statistic alone here:
    ``first_violation_s`` the first F_S crossing, ``onset_s`` the CUSUM change point before
    it; :func:`refine_onsets` replaces both with causal evidence where there is some.
    """
    out = {name: sensor_state(name, ser, thresholds[name], step_s) for name, ser in series.items()}
    hit = [d for d in out.values() if d.state != "serviceable"]
    if len(hit) >= 2:
        # the worst state first, then the largest and most persistent exceedance
        hit.sort(key=lambda d: (STATES.index(d.state), d.exceedance), reverse=True)
        worst = hit[0].state
        candidates = [d for d in hit if d.state == worst]
        scores = rank([d.unit for d in candidates]) if rank and len(candidates) >= 2 else None
        if scores:
            candidates.sort(key=lambda d: scores[d.unit], reverse=True)
            for d in candidates:
                d.evidence.append(
                    {"statistic": "fault-hypothesis log-likelihood gain", "value": scores[d.unit]}
                )
            primary, runner = candidates[0], candidates[1]
            hit = candidates + [d for d in hit if d not in candidates]
            # the primary takes the worst state (a coupled sensor may have crossed higher)
            primary.state = worst
            if scores[primary.unit] - scores[runner.unit] < ambiguous_gap:
                primary.ambiguous = runner.ambiguous = True
        else:
            primary, runner = hit[0], hit[1]
            if (
                runner.state == primary.state
                and runner.exceedance * AMBIGUITY_FACTOR >= primary.exceedance
            ):
                primary.ambiguous = runner.ambiguous = True
        for d in hit[1:]:
            d.affected_by = primary.unit
            d.evidence.append(
                {
                    "note": f"explained by {primary.unit} (smeared through coupling)",
                    "state": d.state,
                }
            )
            d.state = "serviceable"
    return out


def refine_onsets(
    sensors: dict[str, UnitDecision],
    channel_states: dict[str, ChannelState],
    *,
    window_s: float,
    corrections: dict[str, list[tuple[float, float]]] | None = None,
    estimates: dict[str, EnvelopeTest] | None = None,
) -> None:
    """Date a sensor's violation with causal evidence (combined criterion).

    Smoother residuals see a fault before it happens (d_i uses future data): with a
    Gauss-Markov prior of correlation time tau, a large step raises beta_S up to several tau
    earlier, so the backward dates can precede the true onset by minutes. Forward quantities
    are causal: the CUSUM alarms of the sensor's own filter corrections
    (:func:`sensors.correction_cusum`, ``corrections``: (change point, alarm) pairs), the
    alarms of its running estimate leaving its prior envelope
    (:func:`sensors.estimate_envelope`, ``estimates``; the evidence of faults the filter
    observes only slowly, such as gyro steps, whose single corrections stay within noise) and
    the forward channels out of tolerance (:func:`channel_state`). The ones attributable to
    the sensor are those inside its violation span (the run above threshold holding its peak,
    widened by a window before it: a sensor's own test by its alarm, a channel by its onset).
    When there are any, the earliest alarm (correction or estimate alarm, or end of a
    channel's first window out of tolerance) is ``first_violation_s`` and the earliest of
    their change points and window starts is ``onset_s``; otherwise the backward dates of
    :func:`sensor_decisions` stand. The estimate test's change point is the coarsest (where
    the excursion that ended in the alarm left the inner envelope, which noise may have done
    before the fault), so it counts only when its alarm is the first violation. Pairing each
    alarm with its own change point keeps ``onset_s <= first_violation_s``. Both the backward
    and the causal dates are kept in the evidence.
    """
    for d in sensors.values():
        if d.state == "serviceable" or d.first_violation_s is None or d.affected_by:
            continue
        lo, hi = d.violation_span_s or (d.first_violation_s, d.first_violation_s)
        near = [
            (c.onset_s, c.first_violation_s)
            for c in channel_states.values()
            if c.state != "serviceable"
            and c.onset_s is not None
            and c.first_violation_s is not None
            and lo - window_s <= c.onset_s <= hi
        ]
        own = [
            (onset, alarm)
            for onset, alarm in (corrections or {}).get(d.unit, [])
            if lo - window_s <= alarm <= hi
        ]
        env = (estimates or {}).get(d.unit)
        drift = [(o, a) for o, a in (env.events if env else []) if lo - window_s <= a <= hi]
        if near or own or drift:
            note: dict[str, Any] = {
                "note": CAUSAL_NOTE,
                "backward_first_violation_s": d.first_violation_s,
                "backward_onset_s": d.onset_s,
                "forward_channel_violations_s": sorted(a for _, a in near),
                "forward_channel_onsets_s": sorted(o for o, _ in near),
                "correction_alarms_s": sorted(a for _, a in own),
                "correction_change_points_s": sorted(o for o, _ in own),
            }
            if env is not None:
                note["estimate_alarms_s"] = sorted(a for _, a in drift)
                note["estimate_change_points_s"] = sorted(o for o, _ in drift)
                note["estimate_envelope_k"] = env.threshold
            d.evidence.append(note)
            first = min(a for _, a in near + own + drift)
            # the estimate's change point is coarse (the excursion it opens may have begun as
            # noise before the fault): it is a candidate only when its alarm came first
            sharp = near + own + [(o, a) for o, a in drift if a == first]
            d.first_violation_s = first
            d.onset_s = min(o for o, _ in sharp)


def attribute_to_aiding(
    sensors: dict[str, UnitDecision],
    glitches: list[dict[str, Any]],
    *,
    hours: float,
    window_s: float,
) -> bool:
    """Blame the aiding source when GNSS position glitches overlap the sensors' violation.

    An IMU sensor fault corrupts the INS position only through double integration, so its
    position innovations grow smoothly and the filter (prior inflation) keeps tracking; gross
    position outliers (beta above beta_gross) beyond the chance budget are the signature of
    the GNSS itself (measured: none on the 20-min simulated 200-sigma steps of accel_x, gyro_y
    and accel_z and a 1e-4 m/s^3 accel ramp; 695 on the real ArduPilot GNSS fault of 181.BIN).
    When such glitches fall inside the violation span of
    the blamed sensor, every sensor violation is taken as the aiding error smeared into the
    estimates: the sensors become ``affected_by`` ``gnss``. Returns True when it did so.
    """
    pos = [g["t_s"] for g in glitches if g["channel"].startswith("gnss_pos")]
    if len(pos) <= 2 + hours:
        return False
    primary = [d for d in sensors.values() if d.state != "serviceable" and not d.affected_by]
    if not primary:
        return False
    hit = False
    for d in primary:
        lo, hi = d.violation_span_s or (d.first_violation_s or 0.0,) * 2
        if any(lo - window_s <= t <= hi for t in pos):
            hit = True
    if not hit:
        return False
    for d in sensors.values():
        if d.state != "serviceable" or d.affected_by:
            d.evidence.append(
                {
                    "note": "explained by GNSS position glitches in the violation span",
                    "state": d.state,
                    "position_glitches": len(pos),
                }
            )
            d.state = "serviceable"
            d.affected_by = "gnss"
            d.ambiguous = False
    return True


def aiding_decisions(
    channel_states: dict[str, ChannelState],
    sensors: dict[str, UnitDecision],
    *,
    aiding_blamed: bool = False,
) -> dict[str, UnitDecision]:
    """GNSS and baro unit states from their channels, unless a sensor explains them.

    With ``aiding_blamed`` (see :func:`attribute_to_aiding`) the GNSS is at least ``failed``
    when any of its channels is out of tolerance or glitching. A unit's first violation and
    onset are the earliest of its channels at the unit's state.
    """
    imu_failed = any(d.state == "failed" for d in sensors.values())
    units: dict[str, UnitDecision] = {}
    for ch, (state, first, onset, evidence) in channel_states.items():
        unit = "baro" if ch == "baro_alt" else "gnss"
        dec = units.setdefault(unit, UnitDecision(unit=unit))
        by_glitches = any(e.get("statistic") == "glitches" for e in evidence)
        if state != "serviceable" and imu_failed and not by_glitches:
            # an IMU failure shows in the velocity channels: not the aiding source's fault
            dec.evidence.append({"channel": ch, "note": "explained by an IMU sensor failure"})
            state = "serviceable"
        if STATES.index(state) > STATES.index(dec.state):
            dec.first_violation_s, dec.onset_s = first, onset
        elif state == dec.state and state != "serviceable":
            dec.first_violation_s = _earliest(dec.first_violation_s, first)
            dec.onset_s = _earliest(dec.onset_s, onset)
        if aiding_blamed and unit == "gnss" and state != "serviceable":
            state = "failed"
        dec.state = _worst(dec.state, state)
        dec.evidence += [dict(e, channel=ch) for e in evidence]
    return units
