"""Continuous motion of the transport, fast-jet and helicopter profiles.

:class:`_ProfileMotion` extends the manoeuvring flight's motion
(:class:`~navhealth.simulation.trajectory._Motion`: speed ``V``, flight-path angle ``gamma``,
track rate ``r``, pitch offset ``alpha``, no sideslip, no wind) by three things the other
aircraft need:

* a roll offset profile ``phi_x`` on top of the coordinated-turn bank
  ``atan(V r / g0)``: a fast jet's aileron rolls (360 deg about the body x axis while the
  velocity keeps its course);
* pitch that need not follow the path (``pitch_follows_path=False``: ``theta = alpha``, the
  helicopter's attitude, so a vertical climb at ``gamma = 90 deg`` keeps the body level);
  with ``V = 0`` the velocity is zero whatever ``gamma`` and the track, and a track rate is a
  pedal turn in the hover: every quantity stays defined at zero speed;
* rotor vibration (:class:`_Vibration`): a narrow-band displacement of the IMU in NED and a
  narrow-band attitude oscillation at the rotor's 1/rev and N/rev frequencies, switched on and
  off by C2 envelopes (rotor start and stop). The vibration is part of the true motion, so the
  IMU increments, velocity and position stay one consistent trajectory.

Every derivative is analytic: ``v_n``, ``dv_n/dt``, the Euler angles and ``omega_nb_b`` go to
the same integrator as the manoeuvring flight
(:func:`~navhealth.simulation.trajectory._integrate_chunk`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from navhealth.simulation.maneuvering import _Plan
from navhealth.simulation.smooth_profiles import G0, _dds, _ds, _ProfileBuilder, _s
from navhealth.simulation.trajectory import _Motion

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class _Vibration:
    """Sum of sinusoids ``sum_k A_k sin(w_k t + p_k)`` per axis, times an on/off envelope.

    ``w`` (K,) angular frequencies [rad/s]; ``disp`` (K, 3) NED displacement amplitudes [m];
    ``ang`` (K, 3) roll/pitch/heading amplitudes [rad]; ``phase`` (K, 3) [rad]. The envelope
    rises by a smoothstep over ``[t_on, t_on + ramp]`` and falls over ``[t_off - ramp, t_off]``.
    """

    w: FloatArray
    disp: FloatArray
    ang: FloatArray
    phase: FloatArray
    t_on: float
    t_off: float
    ramp: float

    def _envelope(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        T = self.ramp
        u1 = np.clip((t - self.t_on) / T, 0.0, 1.0)
        u2 = np.clip((t - (self.t_off - T)) / T, 0.0, 1.0)
        e = _s(u1) - _s(u2)
        return e, (_ds(u1) - _ds(u2)) / T, (_dds(u1) - _dds(u2)) / T**2

    def _waves(self, t: FloatArray, amp: FloatArray) -> tuple[FloatArray, ...]:
        arg = self.w[None, :, None] * t[:, None, None] + self.phase[None, :, :]
        s, c = np.sin(arg), np.cos(arg)
        w = self.w[None, :, None]
        S = np.einsum("nkj,kj->nj", s, amp)
        dS = np.einsum("nkj,kj->nj", w * c, amp)
        ddS = -np.einsum("nkj,kj->nj", w * w * s, amp)
        return S, dS, ddS

    def translation(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Velocity and acceleration of the displacement ``e(t) S(t)`` [m/s, m/s^2], (n, 3)."""
        e, de, dde = (x[:, None] for x in self._envelope(t))
        S, dS, ddS = self._waves(t, self.disp)
        return de * S + e * dS, dde * S + 2.0 * de * dS + e * ddS

    def rotation(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Roll/pitch/heading offsets and their rates [rad, rad/s], (n, 3)."""
        e, de, _ = (x[:, None] for x in self._envelope(t))
        S, dS, _ = self._waves(t, self.ang)
        return e * S, de * S + e * dS


def rotor_vibration(
    rng: np.random.Generator,
    t_on: float,
    t_off: float,
    *,
    rotor_hz: float = 5.4,
    blades: int = 4,
    accel_1rev: float = 0.2,
    accel_nrev: tuple[float, float, float] = (0.3, 0.3, 0.6),
    angle_1rev: float = 1e-4,
    angle_nrev: float = 5e-5,
    lines: int = 3,
    spread: float = 0.005,
) -> _Vibration:
    """Rotor vibration: narrow bands at ``rotor_hz`` (1/rev) and ``blades * rotor_hz`` (N/rev).

    Each band is ``lines`` sinusoids at ``f (1 + spread u)``, ``u ~ U(-1, 1)``, random phases,
    splitting the band's amplitude equally in power. Amplitudes are of acceleration [m/s^2]
    per NED axis (the displacement amplitude is ``a / w^2``) and of attitude [rad].
    Defaults: a 4-blade main rotor at 324 rpm (1/rev 5.4 Hz, 4/rev 21.6 Hz), 0.2 m/s^2 at
    1/rev on every axis, 0.3/0.3/0.6 m/s^2 (N, E, D) at 4/rev, 0.1 and 0.05 mrad of attitude.
    """
    f = np.concatenate(
        [
            rotor_hz * (1.0 + spread * rng.uniform(-1.0, 1.0, lines)),
            blades * rotor_hz * (1.0 + spread * rng.uniform(-1.0, 1.0, lines)),
        ]
    )
    w = 2.0 * np.pi * f
    split = 1.0 / np.sqrt(lines)
    acc = np.vstack(
        [np.full((lines, 3), accel_1rev), np.tile(np.asarray(accel_nrev, float), (lines, 1))]
    )
    ang = np.vstack([np.full((lines, 3), angle_1rev), np.full((lines, 3), angle_nrev)])
    phase = rng.uniform(0.0, 2.0 * np.pi, (2 * lines, 3))
    return _Vibration(
        w=w,
        disp=split * acc / (w * w)[:, None],
        ang=split * ang,
        phase=phase,
        t_on=t_on,
        t_off=t_off,
        ramp=10.0,
    )


class _ProfileMotion(_Motion):
    """The manoeuvring motion plus a roll offset, free pitch and vibration (module notes)."""

    def __init__(
        self,
        plan: _Plan,
        duration: float,
        hz: float,
        heading0: float,
        *,
        roll: _ProfileBuilder | None = None,
        pitch_follows_path: bool = True,
        vibration: _Vibration | None = None,
    ) -> None:
        super().__init__(plan, duration, hz, heading0)
        self.roll = None if roll is None else roll.build(duration, hz)
        self.pitch_follows_path = pitch_follows_path
        self.vibration = vibration

    def full(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """v_n, dv_n/dt, Euler angles (roll, pitch, heading) and omega_nb_b at times t."""
        V, Vd = self.V.value_rate(t)
        g, gd = self.gamma.value_rate(t)
        r, rd, psi = self.r.value_rate_integral(t)
        psi = psi + self.psi0
        a, ad = self.alpha.value_rate(t)
        cg, sg, cpsi, spsi = np.cos(g), np.sin(g), np.cos(psi), np.sin(psi)
        u = np.stack([cg * cpsi, cg * spsi, -sg], axis=-1)
        du = np.stack(
            [-sg * gd * cpsi - cg * spsi * r, -sg * gd * spsi + cg * cpsi * r, -cg * gd], axis=-1
        )
        v_n = V[:, None] * u
        vdot_n = Vd[:, None] * u + V[:, None] * du
        k = V * r / G0
        phi = np.arctan(k)
        phid = (Vd * r + V * rd) / G0 / (1.0 + k * k)
        if self.roll is not None:
            x, xd = self.roll.value_rate(t)
            phi, phid = phi + x, phid + xd
        theta, thetad = (g + a, gd + ad) if self.pitch_follows_path else (a, ad)
        psid = r
        if self.vibration is not None:
            dv, da = self.vibration.translation(t)
            v_n, vdot_n = v_n + dv, vdot_n + da
            ang, rate = self.vibration.rotation(t)
            phi, theta, psi = phi + ang[:, 0], theta + ang[:, 1], psi + ang[:, 2]
            phid, thetad, psid = phid + rate[:, 0], thetad + rate[:, 1], psid + rate[:, 2]
        sphi, cphi, sth, cth = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
        # ZYX Euler kinematics, as in _Motion.full (psid: the heading rate)
        w_nb = np.stack(
            [
                phid - psid * sth,
                thetad * cphi + psid * cth * sphi,
                -thetad * sphi + psid * cth * cphi,
            ],
            axis=-1,
        )
        return v_n, vdot_n, np.stack([phi, theta, psi], axis=-1), w_nb
