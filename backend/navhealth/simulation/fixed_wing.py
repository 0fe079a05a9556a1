"""Flight plans of the transport and fast-jet profiles.

Both fly the same frame as the manoeuvring flight (:mod:`navhealth.simulation.maneuvering`):
from the ground, a stationary alignment, takeoff run and rotation, a climb to a height that
grows with the duration, the cruise, a descent at the climb speed, a glide path, flare,
rollout and a stationary end; or ``airborne``, the cruise alone from ``t = 0`` (straight and
level at the cruise speed). What differs is the aircraft and its cruise:

* **transport**: cruise 230 m/s; standard-rate turns (3 deg/s; the coordinated bank at 230 m/s
  is ``atan(230 * 3 deg/s / g0) = 50.8 deg``) by 30-180 deg, step climbs and descents of
  1.5-2.5 deg held 30-120 s, speed changes within 210-240 m/s and long straight legs;
* **fast jet**: cruise 190 m/s; sustained 1.4 g level turns (bank ``acos(1 / 1.4) = 44.4
  deg``, 2.9 deg/s at 190 m/s) by 180-720 deg, reversals at the same bank, aileron rolls
  (one or two full 360 deg rolls of 5 s each about the body x axis while the velocity keeps
  its course; peak roll rate 135 deg/s), pull-ups and push-overs of 4-8 deg and speed changes
  within 170-210 m/s.

Turn directions, angles, holds and the order come from the seed; the homing rule of the
manoeuvring cruise keeps the flight within about 100 km of its start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navhealth.simulation.maneuvering import _Cruise, _path, _Plan
from navhealth.simulation.smooth_profiles import G0, _ProfileBuilder, _ramp_mean_sin

#: standard-rate turn [rad/s]
STANDARD_RATE = float(np.deg2rad(3.0))
#: sustained load factor of the fast jet's turns
JET_LOAD_FACTOR = 1.4
_ROLL_S = 5.0  # one aileron roll [s]


@dataclass(frozen=True)
class _Aircraft:
    v_lof: float
    v_climb: float
    v_cruise: float
    v_app: float
    gamma_climb: float
    gamma_desc: float
    h_max: float
    alpha_air: float = float(np.deg2rad(2.5))
    gamma_app: float = float(np.deg2rad(3.0))


TRANSPORT = _Aircraft(75.0, 130.0, 230.0, 70.0, np.deg2rad(5.0), np.deg2rad(3.0), 10000.0)
FAST_JET = _Aircraft(80.0, 150.0, 190.0, 75.0, np.deg2rad(10.0), np.deg2rad(5.0), 6000.0)


class _RollingCruise(_Cruise):
    """:class:`_Cruise` plus aileron rolls on a roll-offset profile."""

    def __init__(self, plan: _Plan, t0: float, heading0: float, run_m: float, V: float) -> None:
        super().__init__(plan, t0, heading0, run_m)
        self.V = V
        self.roll = _ProfileBuilder(0.0)

    def duration(self, kind: str, args: tuple[float, ...]) -> float:
        if kind == "roll":
            return abs(args[0]) * _ROLL_S
        return super().duration(kind, args)

    def fly(self, kind: str, args: tuple[float, ...]) -> None:
        if kind != "roll":
            super().fly(kind, args)
            return
        (n,) = args  # signed number of full rolls
        T = self.duration(kind, args)
        self.roll.ramp(self.t, T, self.roll.value + 2.0 * np.pi * n)
        self._advance("roll", T, self.V * T, self.psi)


def _bank_deg(V: float, rate: float) -> float:
    return float(np.rad2deg(np.arctan(V * rate / G0)))


def _transport_fill(
    rng: np.random.Generator, c: _RollingCruise, t_end: float, D: float, reserve: float
) -> None:
    sign = lambda: float(rng.choice([-1.0, 1.0]))  # noqa: E731
    first = ["turn", "climb_descent"]  # the profile's defining manoeuvres come first
    while True:
        gap = float(np.round(rng.uniform(10.0, 30.0 + min(D, 36000.0) / 60.0)))
        kind = (
            first.pop(0)
            if first
            else str(rng.choice(["turn", "turn", "climb_descent", "speed_change"]))
        )
        home = c.homing_angle()
        args: tuple[float, ...]
        if home is not None or kind == "turn":
            angle = (
                home
                if home is not None
                else sign() * float(np.deg2rad(rng.choice([30.0, 45.0, 90.0, 180.0])))
            )
            kind, args = "turn", (_bank_deg(c.V, STANDARD_RATE), angle)
        elif kind == "climb_descent":
            g = sign() * float(np.deg2rad(rng.uniform(1.5, 2.5)))
            args = (g, float(np.round(rng.uniform(30.0, 120.0))), float(rng.integers(30, 121)))
        else:
            args = (float(rng.integers(210, 241)),)
        if c.t + gap + c.duration(kind, args) + reserve > t_end:
            break
        c.fly("cruise", (gap,))
        c.fly(kind, args)


def _jet_fill(
    rng: np.random.Generator, c: _RollingCruise, t_end: float, D: float, reserve: float
) -> None:
    sign = lambda: float(rng.choice([-1.0, 1.0]))  # noqa: E731
    bank = float(np.rad2deg(np.arccos(1.0 / JET_LOAD_FACTOR)))
    first = ["turn", "roll", "s_turns"]  # the profile's defining manoeuvres come first
    while True:
        gap = float(np.round(rng.uniform(5.0, 15.0 + min(D, 36000.0) / 240.0)))
        angles = [180.0, 360.0] if first else [180.0, 360.0, 720.0]
        kind = (
            first.pop(0)
            if first
            else str(
                rng.choice(["turn", "turn", "roll", "s_turns", "climb_descent", "speed_change"])
            )
        )
        home = c.homing_angle()
        args: tuple[float, ...]
        if home is not None or kind == "turn":
            angle = home if home is not None else sign() * float(np.deg2rad(rng.choice(angles)))
            kind, args = "turn", (bank, angle)
        elif kind == "roll":
            args = (sign() * float(rng.choice([1.0, 2.0])),)
        elif kind == "s_turns":
            args = (sign() * bank, float(rng.choice([1, 3])), float(rng.integers(5, 11)))
        elif kind == "climb_descent":
            g = sign() * float(np.deg2rad(rng.uniform(4.0, 8.0)))
            args = (g, float(np.round(rng.uniform(10.0, 30.0))), float(rng.integers(5, 21)))
        else:
            args = (float(rng.integers(170, 211)),)
        if c.t + gap + c.duration(kind, args) + reserve > t_end:
            break
        c.fly("cruise", (gap,))
        c.fly(kind, args)


def fixed_wing_plan(
    kind: str, duration: float, heading0: float, seed: int, airborne: bool
) -> tuple[_Plan, _ProfileBuilder]:
    """The plan and roll-offset profile of the ``transport`` or ``fast-jet`` profile.

    Raises
    ------
    ValueError
        When a ground-to-ground flight is too short for the climb, cruise and descent.
    """
    ac = TRANSPORT if kind == "transport" else FAST_JET
    fill = _transport_fill if kind == "transport" else _jet_fill
    rng = np.random.default_rng(seed)
    D = duration
    v0 = ac.v_cruise if airborne else 0.0
    V, gam, r = _ProfileBuilder(v0), _ProfileBuilder(0.0), _ProfileBuilder(0.0)
    alp = _ProfileBuilder(ac.alpha_air if airborne else 0.0)
    seg: list[tuple[str, float, float]] = []
    plan = _Plan(V, gam, r, alp, seg)
    if airborne:
        c = _RollingCruise(plan, 0.0, heading0, 0.0, ac.v_cruise)
        fill(rng, c, D, D, 0.0)
        c.fly("cruise", (D - c.t,))
        return plan, c.roll

    t_al = float(np.round(60.0 + 60.0 * min(1.0, (D - 600.0) / 3000.0)))
    seg.append(("alignment", 0.0, t_al))
    t_lo = V.ramp(t_al, 40.0, ac.v_lof)
    alp.ramp(t_lo - 3.0, 4.0, ac.alpha_air)
    V.ramp(t_lo, 30.0, ac.v_climb)
    t_climb = gam.ramp(t_lo, 8.0, ac.gamma_climb)
    seg.append(("takeoff", t_al, t_climb))
    h_agl = float(np.clip(2.0 * D - 800.0, 400.0, ac.h_max))
    t_hold = max(20.0, float(np.round(h_agl / (ac.v_climb * np.sin(ac.gamma_climb)))))
    t_toc = gam.ramp(t_climb + t_hold, 10.0, 0.0)
    seg.append(("climb", t_climb, t_toc))
    run_m, h_top = _path(V, gam, t_toc)

    # descent and approach budget from the end, landing back at the start height
    h_app = 150.0 if D < 1800.0 else 300.0
    ramp_app, ramp_desc = 6.0, 8.0
    loss_app = ac.v_app * ramp_app * 2.0 * _ramp_mean_sin(0.0, -ac.gamma_app)
    t_app_hold = (h_app + loss_app) / (ac.v_app * np.sin(ac.gamma_app))
    loss_desc = ac.v_climb * ramp_desc * 2.0 * _ramp_mean_sin(0.0, -ac.gamma_desc)
    t_desc_hold = (h_top - h_app + loss_desc) / (ac.v_climb * np.sin(ac.gamma_desc))
    t_decel = float(np.ceil(1.875 * (ac.v_climb - ac.v_app) / 1.5))  # peak 1.5 m/s^2
    t_rollout, t_stop_min = 45.0, 30.0
    t_after = 2 * ramp_desc + t_desc_hold + t_decel + 2 * ramp_app + t_app_hold
    t_tod = float(np.floor(D - t_after - 2.0 - t_rollout - t_stop_min))
    c = _RollingCruise(plan, t_toc, heading0, run_m, ac.v_climb)
    need = 2.0 * c.duration("speed_change", (ac.v_cruise,)) + 40.0
    if t_tod - t_toc < need:
        raise ValueError(
            f"a ground-to-ground {kind} flight needs at least {D + need - (t_tod - t_toc):.0f} s "
            f"(got {D:.0f} s); use airborne=True for shorter flights"
        )
    c.fly("cruise", (10.0,))
    c.fly("speed_change", (ac.v_cruise,))
    fill(rng, c, t_tod - c.duration("speed_change", (ac.v_climb,)) - 10.0, D, 30.0)
    c.fly("cruise", (10.0,))
    c.fly("speed_change", (ac.v_climb,))
    c.fly("cruise", (t_tod - c.t,))

    t = gam.ramp(t_tod, ramp_desc, -ac.gamma_desc)
    t = gam.ramp(t + t_desc_hold, ramp_desc, 0.0)
    seg.append(("descent", t_tod, t))
    t_app = t
    t = V.ramp(t, t_decel, ac.v_app)
    t = gam.ramp(t, ramp_app, -ac.gamma_app)
    t_flare = t + t_app_hold
    seg.append(("approach", t_app, t_flare))
    t_td = gam.ramp(t_flare, ramp_app, 0.0)
    alp.ramp(t_td, 4.0, 0.0)
    t_stop = V.ramp(t_td + 2.0, t_rollout, 0.0)
    seg.append(("landing", t_flare, t_stop))
    seg.append(("stop", t_stop, D))
    return plan, c.roll
