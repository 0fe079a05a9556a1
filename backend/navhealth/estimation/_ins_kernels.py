"""Private numba kernels of the INS/GNSS error-state filter and its smoother.

The equations are written out in :mod:`navhealth.estimation.ins_model`; this module only
computes them. Everything here trusts its inputs (float64, C-contiguous, consistent shapes).

Layouts shared with the Python side
-----------------------------------
``lin`` (per epoch, ``LIN_SIZE`` floats) holds what the transition from epoch i-1 to epoch i
was linearised about, so the smoother rebuilds ``Phi_i`` bit for bit instead of storing it:
``[dt, lat, h, v_n(3), f_n(3), C_nb(9, row major), f_b(3), omega_ib_b(3)]``.

``ci`` (int64) and ``cf`` (float64) carry the configuration (indices ``CI_*``, ``CF_*``).
"""

import math

import numba
import numpy as np

from navhealth.estimation._smoother_kernels import (
    lag_chains_step,
    mbf_channel_step,
    mbf_time_step,
)
from navhealth.estimation._ud_kernels import (
    bierman_update,
    innovation_variance,
    robust_weight,
    scalar_update,
    thornton_update,
    ud_diag,
)
from navhealth.kinematics._kernels import (
    normal_gravity_dlat_nb,
    normal_gravity_nb,
    radii_nb,
    strapdown_step,
)

# --- lin layout -------------------------------------------------------------------------------
L_DT = 0
L_LAT = 1
L_H = 2
L_V = 3
L_FN = 6
L_C = 9
L_FB = 18
L_WB = 21
LIN_SIZE = 24

# --- configuration indices ----------------------------------------------------------------------
CI_N = 0  # state dimension n
CI_SA = 1  # first accelerometer scale-factor state, -1 when absent
CI_SG = 2  # first gyro scale-factor state, -1 when absent
CI_BARO = 3  # baro bias state, -1 when absent
CI_ROBUST = 4  # robust mode (MODE_* of _ud_kernels)
CI_ADAPTIVE = 5  # 1: prior inflation while the channel's window F exceeds eta^2
CI_WINDOW = 6  # window length N (samples) of the adaptive trigger
CI_CKPT = 7  # checkpoint interval (epochs) of the covariance record
CI_USE_BARO = 8  # 1: process baro_alt (needs the baro state)
CI_SIZE = 9

CF_TAU_A = 0  # (3) accelerometer Gauss-Markov correlation times [s]
CF_TAU_G = 3  # (3) gyro
CF_SIG_A = 6  # (3) accelerometer GM sigma [m/s^2]
CF_SIG_G = 9  # (3) gyro GM sigma [rad/s]
CF_ND_A = 12  # (3) accelerometer noise density [m/s^2/sqrt(Hz)]
CF_ND_G = 15  # (3) gyro noise density [rad/s/sqrt(Hz)]
CF_TAU_BARO = 18
CF_SIG_BARO = 19
CF_C = 20  # robust limit c (Huber)
CF_THR = 21  # adaptive threshold chi2_thr (gamma^2)
CF_ETA2 = 22  # window tolerance eta^2_N of the adaptive trigger
CF_Q_SF = 23  # scale-factor random-walk PSD [1/s]
CF_R_MIN = 24  # floor on any channel's variance
CF_SIZE = 25

N_CHANNELS = 7  # gnss_pos_n, _e, _d, gnss_vel_n, _e, _d, baro_alt (fixed processing order)
N_NAV = 9  # delta r (3), delta v (3), phi (3)
I_BA = 9
I_BG = 12


@numba.njit(cache=True)
def _skew_into(v0, v1, v2, M, r0, c0):
    """Write [v x] into M[r0:r0+3, c0:c0+3]."""
    M[r0, c0 + 1] = -v2
    M[r0, c0 + 2] = v1
    M[r0 + 1, c0] = v2
    M[r0 + 1, c0 + 2] = -v0
    M[r0 + 2, c0] = -v1
    M[r0 + 2, c0 + 1] = v0


@numba.njit(cache=True)
def build_F(lin, ci, cf, F):
    """Continuous error dynamics dx/dt = F x (ins_model docstring, eqs. F-1 ... F-6)."""
    n = ci[CI_N]
    for i in range(n):
        for j in range(n):
            F[i, j] = 0.0
    lat = lin[L_LAT]
    h = lin[L_H]
    vn = lin[L_V]
    ve = lin[L_V + 1]
    vd = lin[L_V + 2]
    R_M, R_N = radii_nb(lat)
    Rm = R_M + h
    Rn = R_N + h
    sL = math.sin(lat)
    cL = math.cos(lat)
    tL = sL / cL
    W = 7.292115e-5
    g = normal_gravity_nb(lat, h)
    # F_rr, F_rv (position error in NED metres)
    F[0, 0] = -vd / Rm
    F[0, 2] = vn / Rm
    F[1, 0] = ve * tL / Rn
    F[1, 1] = -(vd + vn * tL) / Rn
    F[1, 2] = ve / Rn
    F[0, 3] = 1.0
    F[1, 4] = 1.0
    F[2, 5] = 1.0
    # F_vr
    F[3, 0] = -2.0 * ve * W * cL / Rm - ve * ve / (Rm * Rn * cL * cL)
    F[3, 2] = vn * vd / (Rm * Rm) - ve * ve * tL / (Rn * Rn)
    F[4, 0] = 2.0 * W * (vn * cL - vd * sL) / Rm + vn * ve / (Rm * Rn * cL * cL)
    F[4, 2] = (ve * vd + vn * ve * tL) / (Rn * Rn)
    F[5, 0] = 2.0 * W * ve * sL / Rm
    F[5, 2] = -ve * ve / (Rn * Rn) - vn * vn / (Rm * Rm) + 2.0 * g / (math.sqrt(R_M * R_N) + h)
    # gravity computed at the wrong latitude: ~7.6e-9 s^-2 per metre of dr_n at mid latitudes,
    # the largest term the phi-angle model leaves out (a finite-difference check of the
    # mechanization found it: 5e-6 m/s of dv_d after 10 min per metre of dr_n)
    F[5, 0] += normal_gravity_dlat_nb(lat, h) / Rm
    # F_vv = -[(2 w_ie + w_en) x] + position-coupling terms
    F[3, 3] = vd / Rm
    F[3, 4] = -2.0 * (W * sL + ve * tL / Rn)
    F[3, 5] = vn / Rm
    F[4, 3] = 2.0 * W * sL + ve * tL / Rn
    F[4, 4] = (vd + vn * tL) / Rn
    F[4, 5] = 2.0 * W * cL + ve / Rn
    F[5, 3] = -2.0 * vn / Rm
    F[5, 4] = -2.0 * (W * cL + ve / Rn)
    # F_vphi = [f_n x]
    _skew_into(lin[L_FN], lin[L_FN + 1], lin[L_FN + 2], F, 3, 6)
    # F_phir, F_phiv
    F[6, 0] = -W * sL / Rm
    F[6, 2] = ve / (Rn * Rn)
    F[7, 2] = -vn / (Rm * Rm)
    F[8, 0] = -W * cL / Rm - ve / (Rm * Rn * cL * cL)
    F[8, 2] = -ve * tL / (Rn * Rn)
    F[6, 4] = 1.0 / Rn
    F[7, 3] = -1.0 / Rm
    F[8, 4] = -tL / Rn
    # F_phiphi = -[w_in x]
    w0 = W * cL + ve / Rn
    w1 = -vn / Rm
    w2 = -W * sL - ve * tL / Rn
    _skew_into(-w0, -w1, -w2, F, 6, 6)
    # sensor couplings: F_vba = C_nb, F_phibg = -C_nb
    for i in range(3):
        for j in range(3):
            c = lin[L_C + 3 * i + j]
            F[3 + i, I_BA + j] = c
            F[6 + i, I_BG + j] = -c
    # Gauss-Markov self terms (overwritten exactly in Phi)
    for j in range(3):
        F[I_BA + j, I_BA + j] = -1.0 / cf[CF_TAU_A + j]
        F[I_BG + j, I_BG + j] = -1.0 / cf[CF_TAU_G + j]
    isa = ci[CI_SA]
    if isa >= 0:  # delta f_b = diag(f_b) s_a  ->  F_v,sa = C_nb diag(f_b)
        for i in range(3):
            for j in range(3):
                F[3 + i, isa + j] = lin[L_C + 3 * i + j] * lin[L_FB + j]
    isg = ci[CI_SG]
    if isg >= 0:  # delta w_ib_b = diag(w_ib_b) s_g -> F_phi,sg = -C_nb diag(w_ib_b)
        for i in range(3):
            for j in range(3):
                F[6 + i, isg + j] = -lin[L_C + 3 * i + j] * lin[L_WB + j]
    ib = ci[CI_BARO]
    if ib >= 0:
        F[ib, ib] = -1.0 / cf[CF_TAU_BARO]


@numba.njit(cache=True)
def build_transition(lin, ci, cf, F, Phi, G, q):
    """Phi = I + F dt + (F dt)^2 / 2 with exact GM diagonals; G, q of the discrete noise.

    Noise inputs (p = n - 3): accelerometer white noise -> delta v through C_nb, gyro white
    noise -> phi through -C_nb, then one driving noise per sensor state. q_k = PSD dt for the
    white noises and sigma^2 (1 - exp(-2 dt / tau)) for the Gauss-Markov drivers (exact).
    G is taken at mid-interval, G <- (I + F dt / 2) G, which makes Q second-order accurate.
    """
    n = ci[CI_N]
    p = n - 3
    dt = lin[L_DT]
    build_F(lin, ci, cf, F)
    # Phi = I + A + A^2 / 2, A = F dt. F is sparse (about 66 of 225 entries at 15 states): the
    # products skip its zeros, accumulating (F F)_ij over k in ascending order as a dense sum
    # would, so Phi is bit for bit the dense result (a skipped term is an exact 0 * finite).
    s = np.empty(n)
    for i in range(n):
        for j in range(n):
            s[j] = 0.0
        for k in range(n):
            f = F[i, k]
            if f == 0.0:
                continue
            for j in range(n):
                s[j] += f * F[k, j]
        for j in range(n):
            Phi[i, j] = F[i, j] * dt + 0.5 * s[j] * dt * dt
        Phi[i, i] += 1.0
    for j in range(3):
        Phi[I_BA + j, I_BA + j] = math.exp(-dt / cf[CF_TAU_A + j])
        Phi[I_BG + j, I_BG + j] = math.exp(-dt / cf[CF_TAU_G + j])
    ib = ci[CI_BARO]
    if ib >= 0:
        Phi[ib, ib] = math.exp(-dt / cf[CF_TAU_BARO])
    # G0 then G = (I + F dt / 2) G0
    G0 = np.zeros((n, p))
    for i in range(3):
        for j in range(3):
            c = lin[L_C + 3 * i + j]
            G0[3 + i, j] = c
            G0[6 + i, 3 + j] = -c
    for k in range(n - N_NAV):
        G0[N_NAV + k, 6 + k] = 1.0
    for i in range(n):  # G = G0 + sum_k (0.5 dt F_ik) G0[k] in ascending k, zeros skipped
        for j in range(p):
            G[i, j] = G0[i, j]
        for k in range(n):
            f = F[i, k]
            if f == 0.0:
                continue
            f = 0.5 * dt * f
            for j in range(p):
                G[i, j] += f * G0[k, j]
    for j in range(3):
        q[j] = cf[CF_ND_A + j] ** 2 * dt
        q[3 + j] = cf[CF_ND_G + j] ** 2 * dt
        q[6 + j] = cf[CF_SIG_A + j] ** 2 * (1.0 - math.exp(-2.0 * dt / cf[CF_TAU_A + j]))
        q[9 + j] = cf[CF_SIG_G + j] ** 2 * (1.0 - math.exp(-2.0 * dt / cf[CF_TAU_G + j]))
    k = 12
    if ci[CI_SA] >= 0:
        for _ in range(3):
            q[k] = cf[CF_Q_SF] * dt
            k += 1
    if ci[CI_SG] >= 0:
        for _ in range(3):
            q[k] = cf[CF_Q_SF] * dt
            k += 1
    if ib >= 0:
        q[k] = cf[CF_SIG_BARO] ** 2 * (1.0 - math.exp(-2.0 * dt / cf[CF_TAU_BARO]))


@numba.njit(cache=True)
def build_h(j, lever_n, ci, h):
    """Observation row of channel j (0..6); lever_n = C_nb l at the measurement."""
    n = ci[CI_N]
    for k in range(n):
        h[k] = 0.0
    if j < 3:  # z = r_ins + C_nb l - r_gnss: delta r + [(C_nb l) x] phi
        h[j] = 1.0
        if j == 0:
            h[7] = -lever_n[2]
            h[8] = lever_n[1]
        elif j == 1:
            h[6] = lever_n[2]
            h[8] = -lever_n[0]
        else:
            h[6] = -lever_n[1]
            h[7] = lever_n[0]
    elif j < 6:  # z = v_ins - v_gnss
        h[j] = 1.0
    else:  # z = h_ins - (baro - b_hat) = -delta r_d - x_baro
        h[2] = -1.0
        h[ci[CI_BARO]] = -1.0


@numba.njit(cache=True)
def apply_correction(nav, e):
    """Feed an error estimate e (computed - true) back into nav: nav <- nav - e."""
    lat = nav[0]
    h = nav[2]
    R_M, R_N = radii_nb(lat)
    nav[0] = lat - e[0] / (R_M + h)
    nav[1] = nav[1] - e[1] / ((R_N + h) * math.cos(lat))
    nav[2] = h + e[2]
    nav[3] -= e[3]
    nav[4] -= e[4]
    nav[5] -= e[5]
    # C_true = (I + [phi x]) C_computed: q <- q(phi) * q
    p0 = e[6]
    p1 = e[7]
    p2 = e[8]
    a2 = p0 * p0 + p1 * p1 + p2 * p2
    if a2 < 1e-12:
        c = 1.0 - a2 / 8.0
        s = 0.5 - a2 / 48.0
    else:
        a = math.sqrt(a2)
        c = math.cos(0.5 * a)
        s = math.sin(0.5 * a) / a
    r0, r1, r2, r3 = c, s * p0, s * p1, s * p2
    q0, q1, q2, q3 = nav[6], nav[7], nav[8], nav[9]
    n0 = r0 * q0 - r1 * q1 - r2 * q2 - r3 * q3
    n1 = r0 * q1 + r1 * q0 + r2 * q3 - r3 * q2
    n2 = r0 * q2 - r1 * q3 + r2 * q0 + r3 * q1
    n3 = r0 * q3 + r1 * q2 - r2 * q1 + r3 * q0
    nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
    nav[6] = n0 / nn
    nav[7] = n1 / nn
    nav[8] = n2 / nn
    nav[9] = n3 / nn


@numba.njit(cache=True)
def _dcm(nav, C):
    q0, q1, q2, q3 = nav[6], nav[7], nav[8], nav[9]
    C[0, 0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    C[0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    C[0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    C[1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    C[1, 1] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    C[1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    C[2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    C[2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    C[2, 2] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3


#: largest prior inflation of one update, and the attitude variance it may not push past [rad^2]
S_A_MAX = 1.0e3
ATT_VAR_MAX = 0.05**2


@numba.njit(cache=True)
def _capped_inflation(U, d, h, nu, alpha_nom, r_nom, mode, cf, pd):
    """Prior inflation D <- s_a D of ALGORITHMS 5.3 (Form A), capped; returns s_a.

    s_a = (nu^2 / thr - r_eff) / (h P h') makes the corrected normalised innovation equal the
    threshold. It is capped at S_A_MAX and so that no attitude variance exceeds ATT_VAR_MAX:
    a long GNSS fault also looks like a persistent misfit, and an unbounded inflation of the
    whole prior would then throw the attitude out of the linear range (seen on a real log
    with 800 m GNSS jumps: the navigation state went non-finite).
    """
    w = robust_weight(nu / math.sqrt(alpha_nom), mode, cf[CF_C])
    if not (w > 0.0):
        return 1.0
    r_eff = r_nom / w
    c = alpha_nom - r_nom  # h P h'
    t = nu * nu / cf[CF_THR]
    if c <= 0.0 or t <= r_eff + c:
        return 1.0
    s_a = min((t - r_eff) / c, S_A_MAX)
    ud_diag(U, d, pd)
    p_att = max(pd[6], pd[7], pd[8])
    if p_att > 0.0:
        s_a = min(s_a, ATT_VAR_MAX / p_att)
    if s_a <= 1.0:
        return 1.0
    for k in range(d.shape[0]):
        d[k] *= s_a
    return s_a


@numba.njit(cache=True)
def ins_forward(
    t, dv, dth, nav0, epoch_k,
    gnss_t, gnss_llh, gnss_vel, gnss_r, air_t, air_alt, air_r, lever_b,
    ci, cf, U0, d0,
    rec_lin, rec_x, rec_nav, rec_est, rec_pdiag, rec_pprior, rec_lever,
    rec_nu, rec_rnom, rec_reff, rec_w, rec_sa, rec_alpha, rec_beta, rec_used, rec_tmeas,
    ckpt_U, ckpt_d, full_U, full_d,
):  # fmt: skip
    """Closed-loop forward pass: mechanization at IMU rate, U-D filter at epoch rate.

    epoch_k[i] is the IMU index at which epoch i ends (epoch_k[0] = 0). At each epoch: time
    update with Phi_i (built from rec_lin[i]), then channels 0..6 in order, then feedback of the
    estimate into the navigation solution and the sensor-error estimates, and reset x = 0.
    rec_est holds the running sensor-error estimates (biases, scale factors, baro bias) after
    the epoch's feedback; rec_x the error-state estimate before the reset (x_{i|i}).
    full_U/full_d receive the posterior factors of every epoch when their first dimension is E
    (tests and consistency checks), and are ignored when it is 0.
    """
    n = ci[CI_N]
    p = n - 3
    E = epoch_k.shape[0]
    ckpt = ci[CI_CKPT]
    window = ci[CI_WINDOW]
    mode = ci[CI_ROBUST]
    nav = nav0.copy()
    U = U0.copy()
    d = d0.copy()
    x = np.zeros(n)
    est = np.zeros(n - N_NAV)  # sensor-error estimates (b_a, b_g, s_a, s_g, b_baro)
    F = np.zeros((n, n))
    Phi = np.zeros((n, n))
    G = np.zeros((n, p))
    q = np.zeros(p)
    h = np.zeros(n)
    K = np.zeros(n)
    stats = np.zeros(8)
    C = np.zeros((3, 3))
    lever_n = np.zeros(3)
    dv_c = np.zeros(3)
    dth_c = np.zeros(3)
    dv_p = np.zeros(3)
    dth_p = np.zeros(3)
    z = np.zeros(N_CHANNELS)
    rnom = np.zeros(N_CHANNELS)
    avail = np.zeros(N_CHANNELS, dtype=np.bool_)
    win = np.zeros((N_CHANNELS, max(window, 1)))
    win_n = np.zeros(N_CHANNELS, dtype=np.int64)
    win_sum = np.zeros(N_CHANNELS)
    win_cnt = np.zeros(N_CHANNELS, dtype=np.int64)
    pd = np.zeros(n)
    ig = 0
    ia = 0
    isa = ci[CI_SA]
    isg = ci[CI_SG]
    ib = ci[CI_BARO]
    k_prev = 0
    for i in range(E):
        k_end = epoch_k[i]
        if i > 0:
            # ---- mechanize IMU samples k_prev+1 .. k_end with corrected increments ----
            fn_sum0 = 0.0
            fn_sum1 = 0.0
            fn_sum2 = 0.0
            fb = np.zeros(3)
            wb = np.zeros(3)
            for k in range(k_prev + 1, k_end + 1):
                dtk = t[k] - t[k - 1]
                for a in range(3):
                    sa = est[isa - N_NAV + a] if isa >= 0 else 0.0
                    sg = est[isg - N_NAV + a] if isg >= 0 else 0.0
                    dv_c[a] = (dv[k, a] - est[a] * dtk) / (1.0 + sa)
                    dth_c[a] = (dth[k, a] - est[3 + a] * dtk) / (1.0 + sg)
                    if k == k_prev + 1 and i == 1:
                        dv_p[a] = (dv[k - 1, a] - est[a] * dtk) / (1.0 + sa)
                        dth_p[a] = (dth[k - 1, a] - est[3 + a] * dtk) / (1.0 + sg)
                strapdown_step(nav, dv_c, dth_c, dv_p, dth_p, dtk)
                _dcm(nav, C)
                fn_sum0 += C[0, 0] * dv_c[0] + C[0, 1] * dv_c[1] + C[0, 2] * dv_c[2]
                fn_sum1 += C[1, 0] * dv_c[0] + C[1, 1] * dv_c[1] + C[1, 2] * dv_c[2]
                fn_sum2 += C[2, 0] * dv_c[0] + C[2, 1] * dv_c[1] + C[2, 2] * dv_c[2]
                for a in range(3):
                    fb[a] += dv_c[a]
                    wb[a] += dth_c[a]
                    dv_p[a] = dv_c[a]
                    dth_p[a] = dth_c[a]
            dte = t[k_end] - t[k_prev]
            lin = rec_lin[i]
            lin[L_DT] = dte
            lin[L_LAT] = nav[0]
            lin[L_H] = nav[2]
            for a in range(3):
                lin[L_V + a] = nav[3 + a]
                lin[L_FB + a] = fb[a] / dte
                lin[L_WB + a] = wb[a] / dte
            lin[L_FN] = fn_sum0 / dte
            lin[L_FN + 1] = fn_sum1 / dte
            lin[L_FN + 2] = fn_sum2 / dte
            for a in range(3):
                for b in range(3):
                    lin[L_C + 3 * a + b] = C[a, b]
            # ---- time update (Thornton); the error-state prior stays x = 0 ----
            build_transition(lin, ci, cf, F, Phi, G, q)
            thornton_update(U, d, Phi, G, q, U, d)
            # GM sensor estimates follow their own mean dynamics, so x keeps E[x] = 0
            for a in range(3):
                est[a] *= math.exp(-dte / cf[CF_TAU_A + a])
                est[3 + a] *= math.exp(-dte / cf[CF_TAU_G + a])
            if ib >= 0:
                est[ib - N_NAV] *= math.exp(-dte / cf[CF_TAU_BARO])
        else:
            _dcm(nav, C)
        ud_diag(U, d, rec_pprior[i])  # prior variances: P- - P+ is the variance of x_{i|i}
        if ckpt > 0 and i % ckpt == 0:
            c_i = i // ckpt
            for a in range(n):
                ckpt_d[c_i, a] = d[a]
                for b in range(n):
                    ckpt_U[c_i, a, b] = U[a, b]
        # ---- observations falling in (t[k_prev], t[k_end]] (the latest one) ----
        t_e = t[k_end]
        for j in range(N_CHANNELS):
            avail[j] = False
        g_sel = -1
        while ig < gnss_t.shape[0] and gnss_t[ig] <= t_e + 1e-9:
            g_sel = ig
            ig += 1
        R_M, R_N = radii_nb(nav[0])
        for a in range(3):
            lever_n[a] = C[a, 0] * lever_b[0] + C[a, 1] * lever_b[1] + C[a, 2] * lever_b[2]
            rec_lever[i, a] = lever_n[a]
        rec_tmeas[i, 0] = np.nan
        rec_tmeas[i, 1] = np.nan
        if g_sel >= 0:
            lag = t_e - gnss_t[g_sel]  # INS extrapolated back to the fix time
            z[0] = (nav[0] - gnss_llh[g_sel, 0]) * (R_M + nav[2]) + lever_n[0] - nav[3] * lag
            z[1] = (nav[1] - gnss_llh[g_sel, 1]) * (R_N + nav[2]) * math.cos(nav[0])
            z[1] += lever_n[1] - nav[4] * lag
            z[2] = -(nav[2] - gnss_llh[g_sel, 2]) + lever_n[2] - nav[5] * lag
            for a in range(3):
                z[3 + a] = nav[3 + a] - gnss_vel[g_sel, a]
            for j in range(6):
                rnom[j] = max(gnss_r[g_sel, j], cf[CF_R_MIN])
                avail[j] = not (math.isnan(z[j]) or math.isnan(rnom[j]))
            rec_tmeas[i, 0] = gnss_t[g_sel]
        a_sel = -1
        while ia < air_t.shape[0] and air_t[ia] <= t_e + 1e-9:
            a_sel = ia
            ia += 1
        if a_sel >= 0 and ci[CI_USE_BARO] == 1 and ib >= 0:
            lag = t_e - air_t[a_sel]
            z[6] = (nav[2] + nav[5] * lag) - (air_alt[a_sel] - est[ib - N_NAV])
            rnom[6] = max(air_r, cf[CF_R_MIN])
            avail[6] = not math.isnan(z[6])
            rec_tmeas[i, 1] = air_t[a_sel]
        for j in range(n):
            x[j] = 0.0
        for j in range(N_CHANNELS):
            rec_used[i, j] = 0
            rec_nu[i, j] = np.nan
            rec_beta[i, j] = np.nan
            rec_alpha[i, j] = np.nan
            rec_w[i, j] = np.nan
            rec_reff[i, j] = np.nan
            rec_rnom[i, j] = np.nan
            rec_sa[i, j] = 1.0
            if not avail[j]:
                continue
            build_h(j, lever_n, ci, h)
            nu = z[j]
            for k in range(n):
                nu -= h[k] * x[k]  # nu = z - h x (sequential prior of this channel)
            alpha_nom = innovation_variance(U, d, h, rnom[j])
            beta = nu * nu / alpha_nom
            # Sliding window for the adaptive trigger (ALGORITHMS 5.3). Glitches must go to R,
            # not to P: inflation needs the window mean above the trigger AND at least half
            # the window above gamma^2, which isolated outliers never reach (2.2 % under H0)
            # while a persistent, diverging misfit does.
            adapt = False
            # Only the velocity channels may trigger it: an IMU fault shows there first (one
            # integration), while a GNSS position outage or jump shows in position only; an
            # inflation driven by a burst of position outliers would let the INS follow them
            # (measured: 78 m smoothed error after 2 s bursts of 50 m outliers).
            if ci[CI_ADAPTIVE] == 1 and window > 0 and 3 <= j <= 5:
                slot = win_n[j] % window
                if win_n[j] >= window:
                    win_sum[j] -= win[j, slot]
                    if win[j, slot] > cf[CF_THR]:
                        win_cnt[j] -= 1
                win[j, slot] = beta
                win_sum[j] += beta
                if beta > cf[CF_THR]:
                    win_cnt[j] += 1
                win_n[j] += 1
                if (
                    win_n[j] >= window
                    and win_sum[j] / window > cf[CF_ETA2]
                    and 2 * win_cnt[j] >= window
                ):
                    adapt = True
            s_a = 1.0
            if adapt:
                s_a = _capped_inflation(U, d, h, nu, alpha_nom, rnom[j], mode, cf, pd)
            ok = scalar_update(x, U, d, h, rnom[j], nu, mode, cf[CF_C], False, cf[CF_THR], K, stats)
            rec_nu[i, j] = nu
            rec_rnom[i, j] = rnom[j]
            rec_alpha[i, j] = alpha_nom  # nominal, before any inflation (ALGORITHMS 1.3)
            rec_beta[i, j] = beta
            rec_w[i, j] = stats[2]
            rec_reff[i, j] = stats[3]
            rec_sa[i, j] = s_a
            rec_used[i, j] = 1 if ok else 0
        # ---- record, feed back, reset ----
        ud_diag(U, d, rec_pdiag[i])
        if full_U.shape[0] == E:
            full_U[i] = U
            full_d[i] = d
        for a in range(n):
            rec_x[i, a] = x[a]
        apply_correction(nav, x)
        for a in range(n - N_NAV):
            est[a] += x[N_NAV + a]
            rec_est[i, a] = est[a]
        for a in range(10):
            rec_nav[i, a] = nav[a]
        k_prev = k_end


@numba.njit(cache=True)
def ins_smooth(
    rec_lin, rec_nu, rec_reff, rec_sa, rec_used, rec_lever, ci, cf, ckpt_U, ckpt_d,
    out_dx, out_dPdiag, out_blocks, block_start, lag_states, lag_step, lag_stride, out_lag,
):  # fmt: skip
    """Modified Bryson-Frazier smoother over the closed-loop record (ALGORITHMS 3.1).

    The covariance factors are not stored per epoch: each checkpoint segment is recomputed
    forward from its stored prior (the covariance recursion does not depend on the data), and
    the gains K_j are regenerated by the same Bierman updates, bit for bit. Outputs:
    out_dx[i] = x_{i|i} - x_{i|E} = P_{i|i} lambda_i, out_dPdiag[i] = diag(P Lambda P),
    out_blocks[i, b] = the 3x3 block of P Lambda P starting at state block_start[b].
    When out_lag has Q > 0 rows, also the smoothing errors' lag covariance of the states
    lag_states, sampled at starts j = q lag_stride and lags l lag_step
    (:func:`_smoother_kernels.lag_chains_step`; entries whose lag reaches before epoch 0 are
    left as they were).
    """
    n = ci[CI_N]
    p = n - 3
    E = rec_lin.shape[0]
    ckpt = ci[CI_CKPT]
    nseg = (E + ckpt - 1) // ckpt
    F = np.zeros((n, n))
    Phi = np.zeros((n, n))
    G = np.zeros((n, p))
    q = np.zeros(p)
    h = np.zeros(n)
    xd = np.zeros(n)
    lam = np.zeros(n)
    Lam = np.zeros((n, n))
    Upost = np.zeros((ckpt, n, n))
    dpost = np.zeros((ckpt, n))
    Kbuf = np.zeros((ckpt, N_CHANNELS, n))
    Phibuf = np.zeros((ckpt, n, n))
    abuf = np.zeros((ckpt, N_CHANNELS))
    P = np.zeros((n, n))
    T = np.zeros((n, n))
    v = np.zeros(n)
    nb = block_start.shape[0]
    # smoothing-error lag chains: prior factors of each segment epoch, and the next epoch's
    # prior and transition carried across the sweep (and across segment boundaries)
    do_lag = out_lag.shape[0] > 0
    S = lag_states.shape[0]
    Upri = np.zeros((ckpt if do_lag else 0, n, n))
    dpri = np.zeros((ckpt if do_lag else 0, n))
    U_next = np.eye(n)
    d_next = np.ones(n)
    Phi_next = np.eye(n)
    n_slots = (out_lag.shape[1] - 1) * lag_step // max(lag_stride, 1) + 2 if do_lag else 0
    chW = np.zeros((n, n_slots * S))
    ch_q = -np.ones(n_slots, dtype=np.int64)
    Yl = np.zeros((n, n_slots * S))
    for s in range(nseg - 1, -1, -1):
        a0 = s * ckpt
        b0 = min(a0 + ckpt, E)
        U = ckpt_U[s].copy()
        d = ckpt_d[s].copy()
        # ---- forward recompute of the segment's covariance factors and gains ----
        for i in range(a0, b0):
            if i > a0:
                build_transition(rec_lin[i], ci, cf, F, Phi, G, q)
                thornton_update(U, d, Phi, G, q, U, d)
                Phibuf[i - a0] = Phi
            elif i > 0:  # the checkpoint's own step is needed by the backward sweep only
                build_transition(rec_lin[i], ci, cf, F, Phi, G, q)
                Phibuf[0] = Phi
            if do_lag:
                Upri[i - a0] = U
                dpri[i - a0] = d
            for j in range(N_CHANNELS):
                if rec_used[i, j] == 0:
                    continue
                build_h(j, rec_lever[i], ci, h)
                if rec_sa[i, j] != 1.0:
                    for k in range(n):
                        d[k] *= rec_sa[i, j]
                for k in range(n):
                    xd[k] = 0.0
                abuf[i - a0, j] = bierman_update(xd, U, d, h, rec_reff[i, j], 0.0, Kbuf[i - a0, j])
            Upost[i - a0] = U
            dpost[i - a0] = d
        # ---- backward sweep ----
        for i in range(b0 - 1, a0 - 1, -1):
            Ui = Upost[i - a0]
            di = dpost[i - a0]
            for r in range(n):  # P = U D U'
                for c in range(r, n):
                    acc = 0.0
                    for k in range(c, n):
                        acc += Ui[r, k] * di[k] * Ui[c, k]
                    P[r, c] = acc
                    P[c, r] = acc
            # dx and diag(P T) sum over k in ascending order, as the textbook dot products do,
            # with the entries side by side; P is exactly symmetric (built so), so P[k, r]
            # stands for P[r, k]. T = Lambda P is one BLAS product (2-3x the loops at n = 15;
            # it rounds differently from them, in the last bits).
            for r in range(n):
                v[r] = 0.0
            for k in range(n):  # dx = P lambda
                lk = lam[k]
                for r in range(n):
                    v[r] += P[k, r] * lk
            for r in range(n):
                out_dx[i, r] = v[r]
            np.dot(Lam, P, T)  # T = Lambda P
            for r in range(n):
                v[r] = 0.0
            for k in range(n):  # diag(P T)
                for r in range(n):
                    v[r] += P[k, r] * T[k, r]
            for r in range(n):
                out_dPdiag[i, r] = v[r]
            for bidx in range(nb):
                o = block_start[bidx]
                for r in range(3):
                    for c in range(3):
                        acc = 0.0
                        for k in range(n):
                            acc += P[o + r, k] * T[k, o + c]
                        out_blocks[i, bidx, r, c] = acc
            if do_lag:  # T = Lambda P here; before the channels reuse the workspaces
                if i + 1 < b0:  # epoch i + 1's prior and the step i -> i+1, in the buffers
                    lag_chains_step(
                        i, P, T, Upri[i + 1 - a0], dpri[i + 1 - a0], Phibuf[i + 1 - a0],
                        lag_states, lag_step, lag_stride, chW, ch_q, out_lag, Yl,
                    )  # fmt: skip
                else:  # ... or carried over from the later segment
                    lag_chains_step(
                        i, P, T, U_next, d_next, Phi_next, lag_states, lag_step, lag_stride,
                        chW, ch_q, out_lag, Yl,
                    )  # fmt: skip
                if i == a0:  # the buffers are refilled by the earlier segment
                    U_next[:, :] = Upri[0]
                    d_next[:] = dpri[0]
                    Phi_next[:, :] = Phibuf[0]
            # channels in reverse processing order
            for j in range(N_CHANNELS - 1, -1, -1):
                if rec_used[i, j] == 0:
                    continue
                build_h(j, rec_lever[i], ci, h)
                mbf_channel_step(lam, Lam, h, Kbuf[i - a0, j], rec_nu[i, j], abuf[i - a0, j], v)
            if i > 0:
                # back across the step i-1 -> i: lambda <- Phi' lambda, Lambda <- Phi' Lambda Phi
                mbf_time_step(lam, Lam, Phibuf[i - a0], T, v)
