"""Flight plan of the helicopter profile: hover, pedal turns, low speed and 40 m/s cruise.

The attitude does not follow the path (``pitch_follows_path=False`` in
:class:`~navhealth.simulation.profile_motion._ProfileMotion`): pitch is its own profile, nose
down 6 deg while accelerating, 3 deg nose down in cruise, 5 deg nose up while decelerating
and 2 deg nose up in the hover; roll is the coordinated bank ``atan(V r / g0)`` (zero in the
hover). Vertical climbs and descents are flown at ``gamma = +-90 deg`` with the body level.

From the ground: alignment with the rotor stopped, rotor start (the vibration's envelope
rises over 10 s), a vertical climb to 30 m, a hover with a 90 deg pedal turn, the
transition to 40 m/s and a climb to 300 m, then the cruise: standard-rate-or-30-deg turns,
speed changes within 20-40 m/s, climbs and descents, and hover stops (decelerate to the
hover, a pedal turn, hold, accelerate back); the descent to 30 m, a decelerating approach to
the hover, a vertical landing, rotor stop and a stationary end. ``airborne`` starts at
40 m/s with the rotor at speed and flies the cruise alone.
"""

from __future__ import annotations

import numpy as np

from navhealth.simulation.fixed_wing import STANDARD_RATE, _bank_deg
from navhealth.simulation.maneuvering import _Cruise, _Plan
from navhealth.simulation.smooth_profiles import _ProfileBuilder

V_CRUISE = 40.0  # [m/s]
_PITCH_ACC = float(np.deg2rad(-6.0))
_PITCH_CRUISE = float(np.deg2rad(-3.0))
_PITCH_DEC = float(np.deg2rad(5.0))
_PITCH_HOVER = float(np.deg2rad(2.0))
_VERTICAL_S = 5.0  # speed ramps of the vertical climb and descent [s]
_V_VERTICAL = 2.0  # [m/s]
_H_HOVER = 30.0  # [m] above the start
_H_CRUISE = 300.0  # [m] above the start
_GAMMA_CLIMB = float(np.deg2rad(5.0))
_ROTOR_S = 30.0  # rotor run-up and run-down [s]


class _HeliCruise(_Cruise):
    """:class:`_Cruise` with the helicopter's pitch following accelerations and hover stops."""

    def __init__(self, plan: _Plan, t0: float, heading0: float, run_m: float) -> None:
        super().__init__(plan, t0, heading0, run_m)
        self.V = V_CRUISE

    def duration(self, kind: str, args: tuple[float, ...]) -> float:
        if kind == "speed_change":
            return max(10.0, float(np.ceil(1.875 * abs(args[0] - self.V) / 1.5)))
        if kind == "hover_stop":
            hold, _ = args
            return 2.0 * self.duration("speed_change", (0.0,)) + hold
        return super().duration(kind, args)

    def _speed(self, v_new: float) -> None:
        T = self.duration("speed_change", (v_new,))
        pitch = _PITCH_ACC if v_new > self.V else _PITCH_DEC
        end = _PITCH_HOVER if v_new == 0.0 else _PITCH_CRUISE
        self.p.alpha.ramp(self.t, 3.0, pitch)
        self.p.alpha.ramp(self.t + T - 3.0, 3.0, end)
        self.p.V.ramp(self.t, T, v_new)
        self._advance("transition", T, 0.5 * (self.V + v_new) * T, self.psi)
        self.V = v_new

    def fly(self, kind: str, args: tuple[float, ...]) -> None:
        if kind == "speed_change":
            self._speed(args[0])
        elif kind == "hover_stop":
            hold, pedal = args
            v_back = self.V
            self._speed(0.0)
            t_turn = min(hold, 10.0)
            self.p.r.ramp(self.t, 0.5 * t_turn, pedal / (0.5 * t_turn))
            self.p.r.ramp(self.t + 0.5 * t_turn, 0.5 * t_turn, 0.0)
            self.psi += pedal  # the two ramps turn by r T/2 each
            self._advance("hover", hold, 0.0, self.psi)
            self._speed(v_back)
        else:
            super().fly(kind, args)


def _fill(rng: np.random.Generator, c: _HeliCruise, t_end: float, D: float) -> None:
    sign = lambda: float(rng.choice([-1.0, 1.0]))  # noqa: E731
    reserve = 20.0 + c.duration("speed_change", (V_CRUISE,))
    first = ["turn", "hover_stop"]  # the profile's defining manoeuvres come first
    while True:
        gap = float(np.round(rng.uniform(5.0, 20.0 + min(D, 36000.0) / 240.0)))
        kind = (
            first.pop(0)
            if first
            else str(rng.choice(["turn", "turn", "hover_stop", "climb_descent", "speed_change"]))
        )
        home = c.homing_angle()
        args: tuple[float, ...]
        if home is not None or kind == "turn":
            angle = (
                home
                if home is not None
                else sign() * float(np.deg2rad(rng.choice([45.0, 90.0, 180.0, 360.0])))
            )
            kind, args = "turn", (min(30.0, _bank_deg(c.V, STANDARD_RATE)), angle)
        elif kind == "hover_stop":
            pedal = sign() * float(np.deg2rad(rng.choice([45.0, 90.0, 180.0])))
            args = (float(rng.integers(15, 61)), pedal)
        elif kind == "climb_descent":
            g = sign() * float(np.deg2rad(rng.uniform(3.0, 6.0)))
            args = (g, float(np.round(rng.uniform(10.0, 30.0))), float(rng.integers(10, 31)))
        else:
            args = (float(rng.integers(20, 41)),)
        if c.V < 20.0 and kind == "turn":  # turns only at speed (the coordinated rate)
            kind, args = "speed_change", (V_CRUISE,)
        if c.t + gap + c.duration(kind, args) + reserve > t_end:
            break
        c.fly("cruise", (gap,))
        c.fly(kind, args)
    if c.V != V_CRUISE:
        c.fly("speed_change", (V_CRUISE,))


def _vertical(plan: _Plan, t: float, climb: bool, height: float) -> float:
    """Vertical climb or descent by ``height`` at 2 m/s; returns the end time."""
    V, gam = plan.V, plan.gamma
    g = np.pi / 2 if climb else -np.pi / 2
    t = gam.ramp(t, 1.0, g)  # V = 0: turning the path's direction moves nothing
    t = V.ramp(t, _VERTICAL_S, _V_VERTICAL)
    hold = height / _V_VERTICAL - _VERTICAL_S  # the two ramps climb V T / 2 each
    t = V.ramp(t + hold, _VERTICAL_S, 0.0)
    return gam.ramp(t, 1.0, 0.0)


def helicopter_plan(
    duration: float, heading0: float, seed: int, airborne: bool
) -> tuple[_Plan, float, float]:
    """The plan and the rotor's start and stop times [s] of the helicopter profile.

    Raises
    ------
    ValueError
        When a ground-to-ground flight is shorter than 600 s.
    """
    rng = np.random.default_rng(seed)
    D = duration
    V = _ProfileBuilder(V_CRUISE if airborne else 0.0)
    gam, r = _ProfileBuilder(0.0), _ProfileBuilder(0.0)
    alp = _ProfileBuilder(_PITCH_CRUISE if airborne else 0.0)
    seg: list[tuple[str, float, float]] = []
    plan = _Plan(V, gam, r, alp, seg)
    if airborne:
        c = _HeliCruise(plan, 0.0, heading0, 0.0)
        _fill(rng, c, D, D)
        c.fly("cruise", (D - c.t,))
        return plan, -1e9, 1e9
    if D < 600.0:
        raise ValueError(
            f"a ground-to-ground helicopter flight needs at least 600 s (got {D:.0f} s); "
            "use airborne=True for shorter flights"
        )
    t_al = float(np.round(60.0 + 60.0 * min(1.0, (D - 600.0) / 3000.0)))
    seg.append(("alignment", 0.0, t_al))
    t_on = t_al
    seg.append(("rotor_start", t_on, t_on + _ROTOR_S))
    t = t_on + _ROTOR_S
    alp.ramp(t - 3.0, 3.0, _PITCH_HOVER)
    t1 = _vertical(plan, t, True, _H_HOVER)
    seg.append(("vertical", t, t1))
    # hover with a 90 deg pedal turn (two ramps of the track rate over 5 s each)
    pedal = float(rng.choice([-1.0, 1.0])) * np.pi / 2
    r.ramp(t1 + 5.0, 5.0, pedal / 5.0)
    r.ramp(t1 + 10.0, 5.0, 0.0)
    t2 = t1 + 30.0
    seg.append(("hover", t1, t2))
    c = _HeliCruise(plan, t2, heading0 + pedal, 0.0)
    c.V = 0.0
    c.fly("speed_change", (V_CRUISE,))
    # climb to the cruise height at 40 m/s (5 deg), level off; the descent mirrors it
    hold = (_H_CRUISE - _H_HOVER) / (V_CRUISE * np.sin(_GAMMA_CLIMB)) - 5.0
    t3 = gam.ramp(c.t, 5.0, _GAMMA_CLIMB)
    t4 = gam.ramp(t3 + hold, 5.0, 0.0)
    seg.append(("climb", c.t, t4))
    c.x = c.x + V_CRUISE * (t4 - c.t) * np.array([np.cos(c.psi), np.sin(c.psi)])
    c.t = t4
    # the end, from the back: descent to 30 m, decelerate to the hover, land, rotor stop
    t_desc = 10.0 + hold
    t_dec = c.duration("speed_change", (0.0,))
    t_land = 2.0 + 2.0 * _VERTICAL_S + (_H_HOVER / _V_VERTICAL - _VERTICAL_S)
    t_tail = t_desc + t_dec + 20.0 + t_land + _ROTOR_S + 30.0
    t_tod = float(np.floor(D - t_tail))
    if t_tod - c.t < 60.0:
        raise ValueError(f"helicopter flight of {D:.0f} s too short for a cruise")
    _fill(rng, c, t_tod, D)
    c.fly("cruise", (t_tod - c.t,))
    t = gam.ramp(t_tod, 5.0, -_GAMMA_CLIMB)
    t = gam.ramp(t + hold, 5.0, 0.0)
    seg.append(("descent", t_tod, t))
    c.t = t
    c.fly("speed_change", (0.0,))
    t_hover = c.t + 20.0
    seg.append(("hover", c.t, t_hover))
    t5 = _vertical(plan, t_hover, False, _H_HOVER)
    seg.append(("vertical", t_hover, t5))
    alp.ramp(t5, 3.0, 0.0)
    seg.append(("rotor_stop", t5, t5 + _ROTOR_S))
    seg.append(("stop", t5 + _ROTOR_S, D))
    return plan, t_on, t5 + _ROTOR_S
