"""Private numba kernels of the INS error model: F, Phi, G, q, the observation rows, feedback.

The equations are written out in :mod:`navhealth.estimation.ins_model`; this module only
computes them. Everything here trusts its inputs (float64, C-contiguous, consistent shapes).

Layouts shared with the Python side
-----------------------------------
``lin`` (per epoch, ``LIN_SIZE`` floats) holds what the transition from epoch i-1 to epoch i
was linearised about, so the smoother rebuilds ``Phi_i`` bit for bit instead of storing it:
``[dt, lat, h, v_n(3), f_n(3), C_nb(9, row major), f_b(3), omega_ib_b(3)]``.

``ci`` (int64) and ``cf`` (float64) carry the configuration (indices ``CI_*``, ``CF_*``).

numba caches each kernel keyed on its *own* file: the kernels of :mod:`._ins_kernels` that call
the functions here keep their cached machine code when only this file changes. After editing
it, delete the caches (``make clean-numba``) or the filter and its smoother may run the old
code while a Python-side call (a test's ``build_h``) runs the new one.
"""

import math

import numba
import numpy as np

from navhealth.kinematics._kernels import normal_gravity_dlat_nb, normal_gravity_nb, radii_nb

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
CI_GNSS_FLOOR = 9  # 1: the model's GNSS variances floor the per-fix ones
CI_SIZE = 10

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
CF_R_GNSS = 25  # (6) the model's GNSS variances (position NED [m^2], velocity NED [m^2/s^2])
CF_SIZE = 31

N_CHANNELS = 7  # gnss_pos_n, _e, _d, gnss_vel_n, _e, _d, baro_alt (fixed processing order)
N_NAV = 9  # delta r (3), delta v (3), phi (3)
I_PHI = 6
I_BA = 9
I_BG = 12

#: np.radians(x) is x times this constant (numpy's deg2rad), so the kernel converts a fix's
#: latitude and longitude to the same bits as run_forward's former np.radians of the columns
DEG2RAD = float(np.radians(1.0))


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
def _lever_row(r, L, o, h):
    """Attitude columns of row r of [u x], u = L[o:o+3] (the lever term's sensitivity to phi)."""
    if r == 0:
        h[I_PHI + 1] = -L[o + 2]
        h[I_PHI + 2] = L[o + 1]
    elif r == 1:
        h[I_PHI] = L[o + 2]
        h[I_PHI + 2] = -L[o]
    else:
        h[I_PHI] = -L[o + 1]
        h[I_PHI + 1] = L[o]


@numba.njit(cache=True)
def build_h(j, lever_n, ci, h):
    """Observation row of channel j (0..6).

    lever_n = [C_nb l, C_nb (omega_nb_b x l)] at the measurement (6 floats). With
    C_computed = (I - [phi x]) C_true, a rotated body vector u gives C_computed u - C_true u
    = [(C u) x] phi, so both GNSS blocks are [I, [(C u) x]] on (delta r or delta v, phi).
    """
    n = ci[CI_N]
    for k in range(n):
        h[k] = 0.0
    if j < 3:  # z = r_ins + C_nb l - r_gnss: delta r + [(C_nb l) x] phi
        h[j] = 1.0
        _lever_row(j, lever_n, 0, h)
    elif j < 6:  # z = v_ins + C_nb (w x l) - v_gnss: delta v + [(C_nb (w x l)) x] phi
        h[j] = 1.0
        _lever_row(j - 3, lever_n, 3, h)
    else:  # z = h_ins - (baro - b_hat) = -delta r_d - x_baro
        h[2] = -1.0
        h[ci[CI_BARO]] = -1.0


@numba.njit(cache=True)
def gnss_fix(g, lat_deg, lon_deg, alt, sig_pos, sig_vel, ci, cf, llh, r):
    """Position (lat, lon in rad, h) and the six variances of GNSS fix g.

    Per fix, so that a long flight's (G, 3) and (G, 6) float64 copies are never made (they
    were 26 MB at 10 h / 10 Hz, freed after the pass but left as holes in the heap). The
    values are those run_forward used to build for every fix at once: ``np.radians`` of the
    degrees, the squared per-fix sigmas (the model's variances when the log has none) and,
    with ``ci[CI_GNSS_FLOOR]``, their ``np.maximum`` with the model's (NaN stays NaN).
    ``sig_pos`` / ``sig_vel`` have 0 rows when the log has no per-fix sigmas.
    """
    llh[0] = lat_deg[g] * DEG2RAD
    llh[1] = lon_deg[g] * DEG2RAD
    llh[2] = alt[g]
    if sig_pos.shape[0] == 0:
        for j in range(6):
            r[j] = cf[CF_R_GNSS + j]
        return
    for a in range(3):
        r[a] = sig_pos[g, a] * sig_pos[g, a]
        r[3 + a] = sig_vel[g, a] * sig_vel[g, a]
    if ci[CI_GNSS_FLOOR] == 1:
        for j in range(6):
            if r[j] < cf[CF_R_GNSS + j]:
                r[j] = cf[CF_R_GNSS + j]


@numba.njit(cache=True)
def _lever_terms(C, w_ib, w_in, lever_b, out):
    """out = [C l, C (omega_nb x l)], omega_nb = omega_ib - C' omega_in_n (body axes).

    w_in is omega_ie_n + omega_en_n. The receiver reports its velocity in the local NED frame
    at the antenna; to first order in |l| / R that is v_n + C_nb (omega_nb_b x l) (the rigid
    body's omega_en x (C l) in the IMU's NED frame cancels against the rotation between the
    two local frames, simulation/sampling.py). omega_ib is not corrected for the gyro bias
    here (|b_g| |l|, 1e-4 m/s at 10 m for 1e-5 rad/s).
    """
    w0 = w_ib[0] - (C[0, 0] * w_in[0] + C[1, 0] * w_in[1] + C[2, 0] * w_in[2])
    w1 = w_ib[1] - (C[0, 1] * w_in[0] + C[1, 1] * w_in[1] + C[2, 1] * w_in[2])
    w2 = w_ib[2] - (C[0, 2] * w_in[0] + C[1, 2] * w_in[1] + C[2, 2] * w_in[2])
    c0 = w1 * lever_b[2] - w2 * lever_b[1]
    c1 = w2 * lever_b[0] - w0 * lever_b[2]
    c2 = w0 * lever_b[1] - w1 * lever_b[0]
    for a in range(3):
        out[a] = C[a, 0] * lever_b[0] + C[a, 1] * lever_b[1] + C[a, 2] * lever_b[2]
        out[3 + a] = C[a, 0] * c0 + C[a, 1] * c1 + C[a, 2] * c2


@numba.njit(cache=True)
def omega_in_n(lat, h, vn, ve, out):
    """omega_ie_n + omega_en_n (NED) at (lat, h) with NED velocity (vn, ve)."""
    R_M, R_N = radii_nb(lat)
    W = 7.292115e-5
    out[0] = W * math.cos(lat) + ve / (R_N + h)
    out[1] = -vn / (R_M + h)
    out[2] = -W * math.sin(lat) - ve * math.tan(lat) / (R_N + h)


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
