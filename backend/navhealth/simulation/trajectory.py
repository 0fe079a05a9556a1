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
from navhealth.simulation.maneuvering import MAX_DURATION_S, MIN_DURATION_S, _Plan, _plan
from navhealth.simulation.smooth_profiles import G0

FloatArray = NDArray[np.float64]

__all__ = ["G0", "MAX_DURATION_S", "MIN_DURATION_S", "PHASES", "Trajectory", "reference_flight"]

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
    # the other flight profiles (:mod:`navhealth.simulation.flight_profiles`)
    "rotor_start",
    "vertical",
    "hover",
    "transition",
    "roll",
    "rotor_stop",
)

# 3-point Gauss-Legendre rule on [-1, 1]
_GL_X = np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_GL_W = np.array([5.0, 8.0, 5.0]) / 9.0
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
    start = (float(np.deg2rad(lat0_deg)), float(np.deg2rad(lon0_deg)), float(h0_m))
    return _sample(motion, duration_s, imu_hz, start, plan.segments)


def _sample(
    motion: _Motion,
    duration_s: float,
    imu_hz: float,
    start: tuple[float, float, float],
    plan_segments: list[tuple[str, float, float]],
) -> Trajectory:
    """The trajectory of ``motion`` at the IMU epochs from ``start = (lat, lon, h)`` [rad, m],
    integrated chunk by chunk; the plan's segments snapped to IMU epochs."""
    dt = 1.0 / imu_hz
    N = int(np.floor(duration_s * imu_hz + 1e-9)) + 1
    t = np.arange(N) / imu_hz
    out = {name: np.empty(N) for name in ("lat", "lon", "h")}
    out |= {name: np.empty((N, 3)) for name in ("v_n", "dv", "dtheta", "f_b", "omega_ib_b")}
    out["q_nb"] = np.empty((N, 4))
    order = ("lat", "lon", "h", "v_n", "q_nb", "dv", "dtheta", "f_b", "omega_ib_b")
    pos = start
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
        for name, a, b in plan_segments
    ]
    return Trajectory(t=t, segments=segments, imu_hz=imu_hz, **out)
