"""Private numba kernel: mechanization from one filter epoch to the next at arbitrary times.

A filter epoch ends at a measurement's time, which need not be an IMU sample time. The IMU
interval ``(t[k-1], t[k]]`` that holds such a time is split into two parts with the
increments divided in proportion to time (as KF-GINS does), so the measurement time becomes
the end of one mechanization step and the start of the next. The proportional split is exact
for a constant rate; for a rate changing at ``w'`` it misplaces ``w' h^2 l (1 - l) / 2`` of the
increment between the two parts (``l`` the fraction, ``h`` the IMU interval; 6e-6 rad at
0.5 rad/s^2 and 100 Hz), an error of the state at the split time only: the two parts still sum
to the sample's increment, so the state at the next IMU sample is unaffected to first order.

Two-sample coning and sculling across unequal steps
----------------------------------------------------
The strapdown step (:func:`navhealth.kinematics._kernels.strapdown_step`) corrects with the
previous step's increments, ``1/12 (dth_p x dth)`` and ``1/12 (dth_p x dv + dv_p x dth)``,
which are exact to third order for rates linear in time *when both steps have the same
length h*. With rates ``w = a + b tau`` the exact coning of a step of length h is
``(a x b) h^3 / 12``; with a previous step of length ``h_p`` the two-sample term gives
``(a x b) h h_p (h + h_p) / 24``, so scaling the previous increments by
``s = 2 h^2 / (h_p (h + h_p))`` restores the exact term (s = 1 for h_p = h). The same factor
does it for both sculling cross terms (their ``a x c`` parts cancel for any common factor).
The factor is applied only when the two lengths differ by more than
1e-6 relative, so a uniform IMU grid is integrated exactly as before.

numba caches each kernel keyed on its *own* file: the kernels of :mod:`._ins_kernels` that call
the functions here keep their cached machine code when only this file changes. After editing
it, delete the caches (``make clean-numba``) or the filter and its smoother may run the old
code while a Python-side call (a test's ``build_h``) runs the new one.
"""

import numba

from navhealth.estimation._model_kernels import _dcm
from navhealth.kinematics._kernels import strapdown_step

#: relative difference of consecutive step lengths above which the previous increments are
#: rescaled for the two-sample corrections (a uniform grid differs by rounding only)
H_REL_TOL = 1e-6


@numba.njit(cache=True)
def mechanize_span(
    nav, t, dv, dth, k0, t0, k1, t1, est, isa, isg, first,
    dv_c, dth_c, dv_p, dth_p, hp, dv_s, dth_s, C, acc,
):  # fmt: skip
    """Mechanize from time t0 (in the interval of sample k0) to t1 (in that of sample k1).

    Sample k's interval is ``(t[k-1], t[k]]``; ``t0`` is either ``t[k0]`` (sample k0 used up)
    or inside its interval (its remainder is integrated first). Corrected increments
    ``(y - b dt) / (1 + s)`` use the running estimates ``est`` (biases, scale factors at
    ``isa``/``isg`` - 9 when present). ``dv_p``, ``dth_p`` and ``hp[0]`` carry the previous
    step's corrected increments and length across calls; ``first`` initialises them from
    sample k0 (the increment before the first step). ``C`` receives C_nb after each step,
    ``acc`` accumulates ``[sum C_nb dv (3), sum dv (3), sum dth (3)]``, and ``dth_c`` / ``hp``
    hold the last step's increment and length on return. ``dv_s``, ``dth_s`` are workspaces.
    """
    k = k0 if t0 < t[k0] else k0 + 1
    while k <= k1:
        dt_full = t[k] - t[k - 1]
        a_t = t0 if k == k0 else t[k - 1]
        b_t = t1 if k == k1 else t[k]
        full = k != k0 and b_t == t[k]
        h = dt_full if full else b_t - a_t
        frac = 1.0 if full else h / dt_full
        for a in range(3):
            sa = est[isa - 9 + a] if isa >= 0 else 0.0
            sg = est[isg - 9 + a] if isg >= 0 else 0.0
            yv = dv[k, a] if full else dv[k, a] * frac
            yt = dth[k, a] if full else dth[k, a] * frac
            dv_c[a] = (yv - est[a] * h) / (1.0 + sa)
            dth_c[a] = (yt - est[3 + a] * h) / (1.0 + sg)
            if first:
                dv_p[a] = (dv[k - 1, a] - est[a] * dt_full) / (1.0 + sa)
                dth_p[a] = (dth[k - 1, a] - est[3 + a] * dt_full) / (1.0 + sg)
        if first:  # sample k-1's interval is not in the record: take it as this step's
            hp[0] = h
            first = False
        # one call site of the (large) strapdown step, so that it stays inlined
        if abs(h - hp[0]) > H_REL_TOL * max(h, hp[0]):
            s = 2.0 * h * h / (hp[0] * (h + hp[0]))
            for a in range(3):
                dv_s[a] = dv_p[a] * s
                dth_s[a] = dth_p[a] * s
        else:
            for a in range(3):
                dv_s[a] = dv_p[a]
                dth_s[a] = dth_p[a]
        strapdown_step(nav, dv_c, dth_c, dv_s, dth_s, h)
        _dcm(nav, C)
        acc[0] += C[0, 0] * dv_c[0] + C[0, 1] * dv_c[1] + C[0, 2] * dv_c[2]
        acc[1] += C[1, 0] * dv_c[0] + C[1, 1] * dv_c[1] + C[1, 2] * dv_c[2]
        acc[2] += C[2, 0] * dv_c[0] + C[2, 1] * dv_c[1] + C[2, 2] * dv_c[2]
        for a in range(3):
            acc[3 + a] += dv_c[a]
            acc[6 + a] += dth_c[a]
            dv_p[a] = dv_c[a]
            dth_p[a] = dth_c[a]
        hp[0] = h
        k += 1
