"""Reference trajectory of a maneuvering aircraft and its ideal IMU increments.

The motion is defined by four smooth control profiles of time: the speed ``V`` along the
path, the flight-path angle ``gamma``, the turn (heading) rate ``r = dpsi/dt`` and the angle
of attack ``alpha`` (pitch above the path). Every profile is piecewise: holds joined by quintic
"smoothstep" ramps ``s(u) = 10u^3 - 15u^4 + 6u^5`` whose first and second derivatives vanish at
both ends, so the profiles are C2 and their integrals and derivatives are closed forms. From
them, with no sideslip and no wind:

* heading ``psi = psi0 + int r dt`` (closed form), roll from the coordinated-turn relation
  ``phi = atan(V r / g0)``, pitch ``theta = gamma + alpha``;
* NED velocity ``v_n = V [cos gamma cos psi, cos gamma sin psi, -sin gamma]`` and its
  derivative ``dv_n/dt`` analytically;
* position by quadrature of :func:`navhealth.kinematics.earth.position_rate` (3-point
  Gauss-Legendre per IMU interval, Picard iteration for the latitude dependence of the radii:
  errors far below a micrometre);
* specific force ``f_b = C_bn (dv_n/dt + (2 omega_ie_n + omega_en_n) x v_n - g_n)`` and inertial
  rate ``omega_ib_b = omega_nb_b + C_bn (omega_ie_n + omega_en_n)``, ``omega_nb_b`` from the
  analytic Euler-angle rates;
* the increments ``dv = int f_b dt`` and ``dtheta = int omega_ib_b dt`` over each IMU interval
  ``(t[k-1], t[k]]`` by 3-point Gauss-Legendre quadrature of those continuous functions (all
  profile knots are snapped to IMU epochs, so the integrands are smooth inside every interval).

Nothing here inverts a discrete mechanization step: ``dtheta`` is the plain integral of the
body rate (not the rotation vector, so coning is left for the mechanization to compensate)
and ``dv`` is the integral of specific force in the instantaneous body frame (sculling and
rotation compensation are the mechanization's job). The earth model is
:mod:`navhealth.kinematics.earth`; gravity is normal gravity ``g_n = [0, 0, gamma(lat, h)]``.

The flight plan (:func:`reference_flight`) is a stationary alignment, takeoff run and
rotation, climb, a cruise made of coordinated turns of several rates (always one with a bank of
at least 45 degrees), S-turns, climb/descent steps, speed changes and straight legs, then
descent, approach, flare and landing, rollout and a stationary end. Phases scale with the
duration (10 min to 10 h); turn directions, rates, angles and timing come from the seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from navhealth.kinematics.earth import (
    earth_rate_n,
    normal_gravity,
    radii,
    transport_rate_n,
)
from navhealth.kinematics.rotations import euler_to_dcm, euler_to_quat, quat_to_euler

FloatArray = NDArray[np.float64]

#: standard gravity used only to define the coordinated-turn bank ``tan(phi) = V r / G0``
G0 = 9.80665
#: shortest and longest flight accepted by :func:`reference_flight` [s]
MIN_DURATION_S = 600.0
MAX_DURATION_S = 36000.0
#: phase names that can appear in :attr:`Trajectory.segments`
PHASES = (
    "alignment",
    "takeoff",
    "climb",
    "cruise",
    "turn",
    "s_turns",
    "climb_descent",
    "speed_change",
    "descent",
    "approach",
    "landing",
    "stop",
)

# 3-point Gauss-Legendre rule on [-1, 1]
_GL_X = np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_GL_W = np.array([5.0, 8.0, 5.0]) / 9.0
# 8-point rule for the planning integrals
_GL_X8, _GL_W8 = np.polynomial.legendre.leggauss(8)
# epochs per processing chunk (bounds memory for 10 h flights)
_CHUNK = 1 << 16


@dataclass(frozen=True)
class Trajectory:
    """Reference trajectory sampled at the IMU epochs, with its ideal IMU increments.

    Attributes
    ----------
    t : ndarray, shape (N,)
        IMU epochs [s] since the start, ``t[0] = 0``, uniform step ``1 / imu_hz``.
    lat, lon : ndarray, shape (N,)
        Geodetic latitude and longitude [rad].
    h : ndarray, shape (N,)
        Ellipsoidal height [m].
    v_n : ndarray, shape (N, 3)
        NED velocity over the earth [m/s].
    q_nb : ndarray, shape (N, 4)
        Attitude quaternion body FRD -> NED, scalar first, unit norm.
    dv : ndarray, shape (N, 3)
        Ideal velocity increments ``int f_b dt`` over ``(t[k-1], t[k]]`` [m/s], body FRD; row 0
        covers ``(-1/imu_hz, 0]`` (stationary).
    dtheta : ndarray, shape (N, 3)
        Ideal angle increments ``int omega_ib_b dt`` over the same intervals [rad].
    segments : list of (str, float, float)
        ``(phase, t_start, t_end)`` in time order, covering ``[0, t[-1]]``; names from
        :data:`PHASES`.
    imu_hz : float
        IMU sampling rate [Hz].
    f_b : ndarray, shape (N, 3)
        Specific force at the epochs [m/s^2] (for rate-form output and checks).
    omega_ib_b : ndarray, shape (N, 3)
        Inertial angular rate at the epochs [rad/s].
    """

    t: FloatArray
    lat: FloatArray
    lon: FloatArray
    h: FloatArray
    v_n: FloatArray
    q_nb: FloatArray
    dv: FloatArray
    dtheta: FloatArray
    segments: list[tuple[str, float, float]]
    imu_hz: float
    f_b: FloatArray
    omega_ib_b: FloatArray

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration_s(self) -> float:
        """Time of the last epoch [s]."""
        return float(self.t[-1])

    @property
    def euler(self) -> FloatArray:
        """Roll, pitch, heading (N, 3) [rad], ZYX aerospace sequence, heading in (-pi, pi]."""
        return quat_to_euler(self.q_nb)

    def phase_intervals(self, name: str) -> list[tuple[float, float]]:
        """All ``(t_start, t_end)`` of the segments called ``name`` (empty when none)."""
        if name not in PHASES:
            raise ValueError(f"unknown phase {name!r}; known: {', '.join(PHASES)}")
        return [(a, b) for n, a, b in self.segments if n == name]


# --------------------------------------------------------------------------------------------
# smooth piecewise profiles


def _s(u: FloatArray) -> FloatArray:
    """Smoothstep s(u) = 10u^3 - 15u^4 + 6u^5."""
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def _ds(u: FloatArray) -> FloatArray:
    """s'(u) = 30 u^2 (1 - u)^2."""
    return 30.0 * (u * (1.0 - u)) ** 2


def _int_s(u: FloatArray) -> FloatArray:
    """Integral of s from 0 to u: 2.5u^4 - 3u^5 + u^6 (equals 1/2 at u = 1)."""
    return u**4 * (2.5 + u * (-3.0 + u))


class _Profile:
    """Piecewise C2 profile: piece k on [knots[k], knots[k+1]] goes from a[k] to b[k] by s(u)."""

    def __init__(self, knots: FloatArray, a: FloatArray, b: FloatArray) -> None:
        self.knots, self.a, self.b = knots, a, b
        self.T = np.diff(knots)
        # cumulative integral at the knots, from knots[0]: piece k adds T (a + b) / 2
        self.I = np.concatenate([[0.0], np.cumsum(self.T * 0.5 * (a + b))])

    def _locate(self, t: FloatArray) -> tuple[NDArray[np.intp], FloatArray, FloatArray]:
        k = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, self.a.size - 1)
        T = self.T[k]
        u = np.clip((t - self.knots[k]) / T, 0.0, 1.0)
        return k, T, u

    def value_rate(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """x(t) and dx/dt."""
        k, T, u = self._locate(t)
        d = self.b[k] - self.a[k]
        return self.a[k] + d * _s(u), d * _ds(u) / T

    def value_rate_integral(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """x(t), dx/dt and int_{knots[0]}^t x dt' (constant extension outside the knots)."""
        k, T, u = self._locate(t)
        a = self.a[k]
        d = self.b[k] - a
        x = a + d * _s(u)
        integral = self.I[k] + T * (a * u + d * _int_s(u))
        # outside the knots the profile holds its end values
        integral = integral + np.where(t < self.knots[0], (t - self.knots[0]) * self.a[0], 0.0)
        integral = integral + np.where(t > self.knots[-1], (t - self.knots[-1]) * self.b[-1], 0.0)
        return x, d * _ds(u) / T, integral


class _ProfileBuilder:
    """Collects ramps ``(t_start, t_end, value_to)``; holds fill the gaps."""

    def __init__(self, value0: float) -> None:
        self.value0 = value0
        self.value = value0
        self.t_last = 0.0
        self.ramps: list[tuple[float, float, float]] = []

    def ramp(self, t0: float, duration: float, to: float) -> float:
        """Ramp from the current value to ``to`` over ``[t0, t0 + duration]``; returns the end."""
        if t0 < self.t_last - 1e-9 or duration <= 0.0:
            raise AssertionError("ramps must be in time order with positive duration")
        self.ramps.append((t0, t0 + duration, to))
        self.value = to
        self.t_last = t0 + duration
        return self.t_last

    def build(self, t_end: float, hz: float) -> _Profile:
        """Profile on ``[-1, t_end + 1]`` with every knot snapped to an IMU epoch."""
        knots = [-1.0]
        a: list[float] = []
        b: list[float] = []
        cur = self.value0
        for t0, t1, to in self.ramps:
            s0, s1 = np.round(t0 * hz) / hz, np.round(t1 * hz) / hz
            if s0 > knots[-1]:
                knots.append(s0)
                a.append(cur)
                b.append(cur)
            if s1 <= s0:  # cannot happen for ramps of at least one IMU interval
                raise AssertionError("ramp shorter than an IMU interval")
            knots.append(s1)
            a.append(cur)
            b.append(to)
            cur = to
        knots.append(max(t_end + 1.0, knots[-1] + 1.0))
        a.append(cur)
        b.append(cur)
        return _Profile(np.array(knots), np.array(a), np.array(b))


def _ramp_mean_sin(g1: float, g2: float) -> float:
    """Mean of sin(gamma) over a smoothstep ramp of gamma from g1 to g2."""
    x = (_GL_X8 + 1.0) / 2.0
    return float(np.sum(_GL_W8 * np.sin(g1 + (g2 - g1) * _s(x))) / 2.0)


# --------------------------------------------------------------------------------------------
# flight plan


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
        if name == "cruise" and segs[-1][0] == "cruise":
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


# --------------------------------------------------------------------------------------------
# kinematics


class _Motion:
    """Evaluates the continuous motion of a plan at arbitrary times."""

    def __init__(self, plan: _Plan, duration: float, hz: float, heading0: float) -> None:
        self.V = plan.V.build(duration, hz)
        self.gamma = plan.gamma.build(duration, hz)
        self.r = plan.r.build(duration, hz)
        self.alpha = plan.alpha.build(duration, hz)
        self.psi0 = heading0 - self.r.value_rate_integral(np.zeros(1))[2][0]

    def full(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """v_n, dv_n/dt, Euler angles (roll, pitch, heading) and omega_nb_b at times t."""
        V, Vd = self.V.value_rate(t)
        g, gd = self.gamma.value_rate(t)
        r, rd, psi = self.r.value_rate_integral(t)
        psi = psi + self.psi0
        a, ad = self.alpha.value_rate(t)
        cg, sg, cpsi, spsi = np.cos(g), np.sin(g), np.cos(psi), np.sin(psi)
        u = np.stack([cg * cpsi, cg * spsi, -sg], axis=-1)  # unit tangent
        # du/dt = gamma' du/dgamma + psi' du/dpsi
        du = np.stack(
            [-sg * gd * cpsi - cg * spsi * r, -sg * gd * spsi + cg * cpsi * r, -cg * gd], axis=-1
        )
        v_n = V[:, None] * u
        vdot_n = Vd[:, None] * u + V[:, None] * du
        # coordinated-turn roll phi = atan(V r / g0); d phi/dt by the chain rule
        k = V * r / G0
        phi = np.arctan(k)
        phid = (Vd * r + V * rd) / G0 / (1.0 + k * k)
        theta = g + a
        thetad = gd + ad
        sphi, cphi, sth, cth = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
        # ZYX Euler kinematics: omega_nb_b = [phi' - psi' s(th), th' c(phi) + psi' c(th) s(phi),
        #                                     -th' s(phi) + psi' c(th) c(phi)]
        w_nb = np.stack(
            [phid - r * sth, thetad * cphi + r * cth * sphi, -thetad * sphi + r * cth * cphi],
            axis=-1,
        )
        return v_n, vdot_n, np.stack([phi, theta, psi], axis=-1), w_nb


def _imu(
    kin: tuple[FloatArray, FloatArray, FloatArray, FloatArray], lat: FloatArray, h: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """f_b and omega_ib_b from the motion ``kin = _Motion.full(t)`` at positions (lat, h)."""
    v_n, vdot_n, eul, w_nb = kin
    w_ie = earth_rate_n(lat)
    w_en = transport_rate_n(lat, h, v_n)
    # f_n = dv_n/dt + (2 w_ie + w_en) x v_n - g_n, g_n = [0, 0, gamma]
    f_n = vdot_n + np.cross(2.0 * w_ie + w_en, v_n)
    f_n[:, 2] -= normal_gravity(lat, h)
    C_nb = euler_to_dcm(eul[:, 0], eul[:, 1], eul[:, 2])
    # x_b = C_bn x_n = C_nb' x_n
    f_b = np.einsum("kji,kj->ki", C_nb, f_n)
    w_ib = w_nb + np.einsum("kji,kj->ki", C_nb, w_ie + w_en)
    return f_b, w_ib


def _integrate_chunk(
    motion: _Motion, t_ep: FloatArray, dt: float, start: tuple[float, float, float]
) -> tuple[FloatArray, ...]:
    """Everything at a run of consecutive epochs, given the position at ``t_ep[0] - dt``.

    Returns lat, lon, h, v_n, q_nb, f_b and omega_ib_b at the epochs and the increments
    dv, dtheta over ``(t_ep - dt, t_ep]`` (the order of ``reference_flight``'s ``order``).
    Position: 3-point Gauss-Legendre per interval, cumulated; inside an interval the slowly
    varying lat and h enter the radii, gravity and earth terms by linear interpolation
    (error ~ dt^2/8 lat'', far below 1e-12 relative).
    """
    n = t_ep.size
    frac = 0.5 * (1.0 + _GL_X)  # node positions within an interval, in [0, 1]
    tn = (t_ep[:, None] - dt + dt * frac[None, :]).ravel()
    kin = motion.full(tn)
    v_nodes = kin[0]
    w = 0.5 * dt * _GL_W

    def cumulative(rate: FloatArray, x0: float) -> FloatArray:
        return x0 + np.cumsum(rate.reshape(n, 3) @ w)

    def at_nodes(x_ep: FloatArray, x0: float) -> FloatArray:
        prev = np.concatenate([[x0], x_ep[:-1]])
        return (prev[:, None] + (x_ep - prev)[:, None] * frac[None, :]).ravel()

    lat0, lon0, h0 = start
    # dh/dt = -v_d depends on time only
    h_ep = cumulative(-v_nodes[:, 2], h0)
    h_n = at_nodes(h_ep, h0)
    # dlat/dt = v_n / (R_M(lat) + h): Picard iteration on the weak latitude dependence
    lat_n = np.full(tn.size, lat0)
    for _ in range(4):
        R_M = radii(lat_n)[0]
        lat_ep = cumulative(v_nodes[:, 0] / (R_M + h_n), lat0)
        lat_n = at_nodes(lat_ep, lat0)
    R_N = radii(lat_n)[1]
    lon_ep = cumulative(v_nodes[:, 1] / ((R_N + h_n) * np.cos(lat_n)), lon0)

    f_b, w_ib = _imu(kin, lat_n, h_n)
    dv = np.einsum("kij,i->kj", f_b.reshape(n, 3, 3), w)
    dth = np.einsum("kij,i->kj", w_ib.reshape(n, 3, 3), w)
    # the state and the rates at the epochs themselves
    kin = motion.full(t_ep)
    f_ep, w_ep = _imu(kin, lat_ep, h_ep)
    q_ep = euler_to_quat(kin[2][:, 0], kin[2][:, 1], kin[2][:, 2])
    return lat_ep, lon_ep, h_ep, kin[0], q_ep, dv, dth, f_ep, w_ep


def reference_flight(
    duration_s: float = 3600.0,
    *,
    imu_hz: float = 100.0,
    lat0_deg: float = 55.75,
    lon0_deg: float = 37.6,
    h0_m: float = 180.0,
    heading0_deg: float = 30.0,
    seed: int = 0,
) -> Trajectory:
    """Reference trajectory of a maneuvering flight and its ideal IMU increments.

    Parameters
    ----------
    duration_s : float
        Flight duration [s], from 600 (10 min) to 36000 (10 h).
    imu_hz : float
        IMU rate [Hz], 10 to 2000.
    lat0_deg, lon0_deg : float
        Start position [deg]; ``|lat0_deg| <= 75``.
    h0_m : float
        Start (and landing) ellipsoidal height [m], -500 to 5000.
    heading0_deg : float
        Runway heading [deg].
    seed : int
        Seed of the maneuver schedule (turn directions, banks, angles, timing).

    Returns
    -------
    Trajectory
        Epochs ``t = k / imu_hz`` up to ``duration_s``, the exact state at each epoch and the
        increments over each interval (module docstring).

    Notes
    -----
    The cruise steers back towards the start when it is more than 100 km away, so even a 10 h
    flight stays within a few hundred kilometres of ``(lat0, lon0)``.
    """
    checks = [
        (
            MIN_DURATION_S <= duration_s <= MAX_DURATION_S,
            f"duration_s must be in [{MIN_DURATION_S:.0f}, {MAX_DURATION_S:.0f}] s "
            f"(10 min to 10 h); got {duration_s}",
        ),
        (10.0 <= imu_hz <= 2000.0, f"imu_hz must be in [10, 2000]; got {imu_hz}"),
        (abs(lat0_deg) <= 75.0, f"|lat0_deg| must be <= 75; got {lat0_deg}"),
        (-500.0 <= h0_m <= 5000.0, f"h0_m must be in [-500, 5000]; got {h0_m}"),
        (
            np.isfinite(lon0_deg) and np.isfinite(heading0_deg),
            "lon0_deg, heading0_deg must be finite",
        ),
    ]
    for ok, msg in checks:
        if not ok:
            raise ValueError(msg)
    duration_s, imu_hz = float(duration_s), float(imu_hz)
    heading0 = float(np.deg2rad(heading0_deg))
    plan = _plan(duration_s, heading0, int(seed))
    motion = _Motion(plan, duration_s, imu_hz, heading0)

    dt = 1.0 / imu_hz
    N = int(np.floor(duration_s * imu_hz + 1e-9)) + 1
    t = np.arange(N) / imu_hz
    out = {name: np.empty(N) for name in ("lat", "lon", "h")}
    out |= {name: np.empty((N, 3)) for name in ("v_n", "dv", "dtheta", "f_b", "omega_ib_b")}
    out["q_nb"] = np.empty((N, 4))
    order = ("lat", "lon", "h", "v_n", "q_nb", "dv", "dtheta", "f_b", "omega_ib_b")
    pos = (float(np.deg2rad(lat0_deg)), float(np.deg2rad(lon0_deg)), float(h0_m))
    for k0 in range(0, N, _CHUNK):
        sl = slice(k0, min(N, k0 + _CHUNK))
        for name, value in zip(order, _integrate_chunk(motion, t[sl], dt, pos), strict=True):
            out[name][sl] = value
        pos = (
            float(out["lat"][sl.stop - 1]),
            float(out["lon"][sl.stop - 1]),
            float(out["h"][sl.stop - 1]),
        )
    t_last = float(t[-1])
    segments = [
        (
            name,
            float(np.round(a * imu_hz) / imu_hz),
            min(float(np.round(b * imu_hz) / imu_hz), t_last),
        )
        for name, a, b in plan.segments
    ]
    return Trajectory(t=t, segments=segments, imu_hz=imu_hz, **out)
