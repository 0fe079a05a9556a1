"""Smooth piecewise control profiles: holds joined by quintic smoothstep ramps.

A ramp ``s(u) = 10u^3 - 15u^4 + 6u^5`` has vanishing first and second derivatives at both
ends, so a profile made of holds and ramps is C2 and its value, rate and integral are closed
forms (:class:`_Profile`). :class:`_ProfileBuilder` collects ramps in time order and snaps every
knot to an IMU epoch, so the integrands of the IMU increments are smooth inside every interval.
Shared by every flight profile (:mod:`navhealth.simulation.trajectory`,
:mod:`navhealth.simulation.maneuvering`, :mod:`navhealth.simulation.flight_profiles`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: standard gravity used only to define the coordinated-turn bank ``tan(phi) = V r / G0``
G0 = 9.80665

# 8-point Gauss-Legendre rule on [-1, 1] for the planning integrals
_GL_X8, _GL_W8 = np.polynomial.legendre.leggauss(8)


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


def _dds(u: FloatArray) -> FloatArray:
    """s''(u) = 60 u (1 - u) (1 - 2u)."""
    return 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
