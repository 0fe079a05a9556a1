"""The manoeuvring flight plan of :func:`~navhealth.simulation.trajectory.reference_flight`.

A stationary alignment, takeoff run and rotation, climb, a cruise made of coordinated turns of
several rates (always one with a bank of at least 45 degrees), S-turns, climb/descent steps,
speed changes and straight legs, then descent, approach, flare and landing, rollout and a
stationary end. Phases scale with the duration (10 min to 10 h); turn directions, rates,
angles and timing come from the seed. :class:`_Cruise` (the manoeuvre primitives with dead
reckoning for the homing rule) is shared with the other profiles
(:mod:`navhealth.simulation.flight_profiles`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navhealth.simulation.smooth_profiles import (
    _GL_W8,
    _GL_X8,
    G0,
    _ProfileBuilder,
    _ramp_mean_sin,
)

#: shortest and longest flight accepted by :func:`reference_flight` [s]
MIN_DURATION_S = 600.0
MAX_DURATION_S = 36000.0


@dataclass
class _Plan:
    V: _ProfileBuilder
    gamma: _ProfileBuilder
    r: _ProfileBuilder
    alpha: _ProfileBuilder
    segments: list[tuple[str, float, float]]


_V_LOF = 80.0  # lift-off speed [m/s]
_V_CLIMB = 110.0  # climb and descent speed [m/s]
_V_APP = 72.0  # approach speed [m/s]
_GAMMA_CLIMB = np.deg2rad(6.0)
_GAMMA_DESC = np.deg2rad(4.0)
_GAMMA_APP = np.deg2rad(3.0)
_ALPHA_AIR = np.deg2rad(2.5)
_HOME_RADIUS_M = 100e3
_T_GAMMA = 8.0  # flight-path angle ramps in cruise [s]


def _plan(duration: float, heading0: float, seed: int) -> _Plan:
    """Schedule the phases and the cruise maneuvers (times in seconds, not yet snapped)."""
    rng = np.random.default_rng(seed)
    D = duration
    V = _ProfileBuilder(0.0)
    gam = _ProfileBuilder(0.0)
    r = _ProfileBuilder(0.0)
    alp = _ProfileBuilder(0.0)
    seg: list[tuple[str, float, float]] = []

    # alignment: stationary, 60 s for short flights up to 120 s from an hour on
    t_al = float(np.round(60.0 + 60.0 * min(1.0, (D - MIN_DURATION_S) / 3000.0)))
    seg.append(("alignment", 0.0, t_al))

    # takeoff run, rotation and lift-off
    t_lo = V.ramp(t_al, 40.0, _V_LOF)
    alp.ramp(t_lo - 3.0, 4.0, _ALPHA_AIR)
    V.ramp(t_lo, 30.0, _V_CLIMB)
    t_climb = gam.ramp(t_lo, 8.0, _GAMMA_CLIMB)
    seg.append(("takeoff", t_al, t_climb))

    # climb to a cruise height that grows with the duration
    h_agl = float(np.clip(2.0 * D - 800.0, 400.0, 10000.0))
    t_hold = max(20.0, float(np.round(h_agl / (_V_CLIMB * np.sin(_GAMMA_CLIMB)))))
    t_toc = gam.ramp(t_climb + t_hold, 10.0, 0.0)
    seg.append(("climb", t_climb, t_toc))
    run_m, h_top = _path(V, gam, t_toc)

    # descent and approach budget (from the end), landing back at the start height
    h_app = 150.0 if D < 1800.0 else 300.0
    ramp_app = 6.0
    loss_app_ramps = _V_APP * ramp_app * 2.0 * _ramp_mean_sin(0.0, -_GAMMA_APP)
    t_app_hold = (h_app + loss_app_ramps) / (_V_APP * np.sin(_GAMMA_APP))
    ramp_desc = 8.0
    loss_desc_ramps = _V_CLIMB * ramp_desc * 2.0 * _ramp_mean_sin(0.0, -_GAMMA_DESC)
    t_desc_hold = (h_top - h_app + loss_desc_ramps) / (_V_CLIMB * np.sin(_GAMMA_DESC))
    t_decel = 30.0
    t_rollout = 45.0
    t_stop_min = 30.0
    t_after_cruise = (
        2 * ramp_desc
        + t_desc_hold
        + t_decel
        + ramp_app
        + t_app_hold
        + ramp_app
        + 2.0
        + t_rollout
        + t_stop_min
    )
    t_tod = float(np.floor(D - t_after_cruise))

    plan = _Plan(V, gam, r, alp, seg)
    _cruise(rng, plan, D, t_toc, t_tod, heading0, run_m)

    # descent at the climb speed
    t = gam.ramp(t_tod, ramp_desc, -_GAMMA_DESC)
    t = gam.ramp(t + t_desc_hold, ramp_desc, 0.0)
    seg.append(("descent", t_tod, t))
    # approach: level deceleration, glide path
    t_app = t
    t = V.ramp(t, t_decel, _V_APP)
    t = gam.ramp(t, ramp_app, -_GAMMA_APP)
    t_flare = t + t_app_hold
    seg.append(("approach", t_app, t_flare))
    # flare, touchdown, derotation, rollout to a stop
    t_td = gam.ramp(t_flare, ramp_app, 0.0)
    alp.ramp(t_td, 4.0, 0.0)
    t_stop = V.ramp(t_td + 2.0, t_rollout, 0.0)
    seg.append(("landing", t_flare, t_stop))
    seg.append(("stop", t_stop, D))
    return plan


def _path(V: _ProfileBuilder, gam: _ProfileBuilder, t_end: float) -> tuple[float, float]:
    """Ground distance int V cos(gamma) dt and height gain int V sin(gamma) dt from 0 to
    t_end, of the profiles built so far (8-point Gauss-Legendre per second)."""
    pv, pg = V.build(t_end, 1.0), gam.build(t_end, 1.0)
    edges = np.arange(0.0, np.ceil(t_end) + 1.0)
    tn = (edges[:-1, None] + 0.5 + 0.5 * _GL_X8[None, :]).ravel()
    v, g = pv.value_rate(tn)[0], pg.value_rate(tn)[0]
    w = 0.5 * np.tile(_GL_W8, edges.size - 1)
    return float(w @ (v * np.cos(g))), float(w @ (v * np.sin(g)))


class _Cruise:
    """Appends cruise maneuvers to the profiles, with dead reckoning for the homing rule.

    Every maneuver is a ``(kind, args)`` pair; :meth:`duration` gives its length before it is
    flown, :meth:`fly` appends it. Turn rates follow the coordinated-turn relation
    ``r = g0 tan(bank) / V`` at the current speed, so the bank equals the requested one.
    """

    def __init__(self, plan: _Plan, t0: float, heading0: float, run_m: float) -> None:
        self.p = plan
        self.t = t0
        self.V = _V_CLIMB
        self.psi = heading0
        # approximate north, east offset from the start [m]; the runway and climb are straight
        self.x = run_m * np.array([np.cos(heading0), np.sin(heading0)])

    @staticmethod
    def _t_roll(bank_deg: float) -> float:
        """Roll-in time [s]: a 45 deg bank is reached in 7 s (peak roll rate ~12 deg/s)."""
        return float(np.ceil(2.0 + abs(bank_deg) / 10.0))

    def _rate(self, bank_deg: float) -> float:
        return G0 * float(np.tan(np.deg2rad(bank_deg))) / self.V

    def _turn_plan(self, bank_deg: float, angle: float) -> tuple[float, float, float]:
        """Signed rate, roll time and hold of a turn by ``angle`` [rad, signed]."""
        rate = float(np.sign(angle)) * self._rate(bank_deg)
        t_in = self._t_roll(bank_deg)
        # the two ramps turn by |r| t_in together, the hold by |r| hold
        return rate, t_in, max(0.0, abs(angle) / abs(rate) - t_in)

    def duration(self, kind: str, args: tuple[float, ...]) -> float:
        """Length [s] of a maneuver if it were flown now."""
        if kind == "cruise":
            return args[0]
        if kind == "turn":
            _, t_in, hold = self._turn_plan(*args)
            return 2.0 * t_in + hold
        if kind == "s_turns":
            bank, n_rev, hold = args
            return (2.0 * self._t_roll(bank) + hold) * (n_rev + 1)
        if kind == "climb_descent":
            _, hold, level = args
            return 4.0 * _T_GAMMA + 2.0 * hold + level
        return max(10.0, float(np.ceil(1.875 * abs(args[0] - self.V))))  # peak 1 m/s^2

    def _advance(self, name: str, T: float, chord: float, psi_mean: float) -> None:
        self.x = self.x + chord * np.array([np.cos(psi_mean), np.sin(psi_mean)])
        segs = self.p.segments
        if name == "cruise" and segs and segs[-1][0] == "cruise":
            segs[-1] = ("cruise", segs[-1][1], self.t + T)
        else:
            segs.append((name, self.t, self.t + T))
        self.t += T

    def fly(self, kind: str, args: tuple[float, ...]) -> None:
        """Append a maneuver at the current time."""
        t, p = self.t, self.p
        T = self.duration(kind, args)
        if kind == "cruise":
            self._advance(kind, T, self.V * T, self.psi)
        elif kind == "turn":
            rate, t_in, hold = self._turn_plan(*args)
            p.r.ramp(t, t_in, rate)
            p.r.ramp(t + t_in + hold, t_in, 0.0)
            dpsi = rate * (t_in + hold)
            # chord of the arc: L sin(dpsi/2) / (dpsi/2)
            self._advance(kind, T, self.V * T * np.sinc(dpsi / (2.0 * np.pi)), self.psi + dpsi / 2)
            self.psi += dpsi
        elif kind == "s_turns":
            # an odd number of reversals between equal holds: no net heading change
            bank, n_rev, hold = args
            rate, t_in = self._rate(bank), self._t_roll(bank)
            tc = p.r.ramp(t, t_in, rate)
            for _ in range(int(n_rev)):
                rate = -rate
                tc = p.r.ramp(tc + hold, 2.0 * t_in, rate)
            p.r.ramp(tc + hold, t_in, 0.0)
            self._advance(kind, T, self.V * T, self.psi)
        elif kind == "climb_descent":
            # up (or down) and back by the same flight-path angle and time: no net height change
            g, hold, level = args
            tc = p.gamma.ramp(t, _T_GAMMA, g)
            tc = p.gamma.ramp(tc + hold, _T_GAMMA, 0.0)
            tc = p.gamma.ramp(tc + level, _T_GAMMA, -g)
            p.gamma.ramp(tc + hold, _T_GAMMA, 0.0)
            self._advance(kind, T, self.V * T, self.psi)
        else:
            (v_new,) = args
            p.V.ramp(t, T, v_new)
            self._advance(kind, T, 0.5 * (self.V + v_new) * T, self.psi)
            self.V = v_new

    def homing_angle(self) -> float | None:
        """Turn angle towards the start when beyond the homing radius and not heading back
        already (within 20 deg), else None."""
        if np.hypot(*self.x) < _HOME_RADIUS_M:
            return None
        bearing = np.arctan2(-self.x[1], -self.x[0])
        d = (bearing - self.psi + np.pi) % (2.0 * np.pi) - np.pi
        return None if abs(d) < np.deg2rad(20.0) else float(d)


def _cruise(
    rng: np.random.Generator,
    plan: _Plan,
    D: float,
    t0: float,
    t_end: float,
    heading0: float,
    run_m: float,
) -> None:
    """Fill ``[t0, t_end]`` with maneuvers; the cruise ends level at the climb speed.

    ``run_m`` is the ground distance already covered along ``heading0`` (runway and climb).
    """
    c = _Cruise(plan, t0, heading0, run_m)
    sign = lambda: float(rng.choice([-1.0, 1.0]))  # noqa: E731
    # the mandatory maneuvers, in random order: a steep turn, S-turns, a climb and descent
    steep = (float(rng.uniform(47.0, 55.0)), sign() * np.deg2rad(rng.choice([90.0, 180.0, 270.0])))
    mandatory = [
        ("turn", steep),
        ("s_turns", (sign() * 30.0, 3.0, 8.0)),
        ("climb_descent", (sign() * np.deg2rad(3.0), 15.0, 10.0)),
    ]
    mandatory = [mandatory[i] for i in rng.permutation(len(mandatory))]
    need = sum(6.0 + c.duration(k, a) for k, a in mandatory)
    if t_end - t0 < need:  # cannot happen for durations >= MIN_DURATION_S
        raise AssertionError(f"cruise too short for the maneuvers ({t_end - t0:.0f} s < {need})")
    for kind, margs in mandatory:
        c.fly("cruise", (6.0,))
        c.fly(kind, margs)

    banks = np.array([15.0, 20.0, 25.0, 30.0, 35.0, 45.0, 50.0])
    gap_max = 8.0 + D / 120.0  # straight legs grow with the duration
    reserve = 60.0  # final straight leg and speed restore before the descent
    while True:
        gap = float(np.round(rng.uniform(8.0, gap_max)))
        kind = str(rng.choice(["turn", "turn", "s_turns", "climb_descent", "speed_change"]))
        home = c.homing_angle()
        args: tuple[float, ...]
        if home is not None:  # far out and heading away: turn back first
            kind, args = "turn", (float(rng.choice(banks)), home)
        elif kind == "turn":
            angle = sign() * float(np.deg2rad(rng.choice([45.0, 90.0, 180.0, 360.0])))
            args = (float(rng.choice(banks)), angle)
        elif kind == "s_turns":
            n_rev = float(rng.choice([1, 3, 5]))
            args = (sign() * float(rng.uniform(20.0, 35.0)), n_rev, float(rng.integers(4, 16)))
        elif kind == "climb_descent":
            hold = float(np.round(rng.uniform(10.0, 20.0 + min(D, 3600.0) / 60.0)))
            g = sign() * float(np.deg2rad(rng.uniform(1.5, 4.0)))
            args = (g, hold, float(rng.integers(10, 61)))
        else:
            args = (float(rng.integers(110, 151)),)
        if c.t + gap + c.duration(kind, args) + reserve > t_end:
            break
        c.fly("cruise", (gap,))
        c.fly(kind, args)
    if c.V != _V_CLIMB:
        c.fly("cruise", (10.0,))
        c.fly("speed_change", (_V_CLIMB,))
    c.fly("cruise", (t_end - c.t,))
