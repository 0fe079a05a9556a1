"""Private numba kernels of the INS/GNSS error-state filter and its smoother.

The error model (layouts ``lin``, ``ci``, ``cf``, F, Phi, the observation rows, feedback) is
in :mod:`._model_kernels` and re-exported here; this module holds the forward pass and the
smoother over its record. Everything here trusts its inputs (float64, C-contiguous,
consistent shapes).
"""

import math

import numba
import numpy as np

from navhealth.estimation._model_kernels import (  # noqa: F401 (re-exported)
    CF_C,
    CF_ETA2,
    CF_ND_A,
    CF_ND_G,
    CF_Q_SF,
    CF_R_GNSS,
    CF_R_MIN,
    CF_SIG_A,
    CF_SIG_BARO,
    CF_SIG_G,
    CF_SIZE,
    CF_TAU_A,
    CF_TAU_BARO,
    CF_TAU_G,
    CF_THR,
    CI_ADAPTIVE,
    CI_BARO,
    CI_CKPT,
    CI_GNSS_FLOOR,
    CI_N,
    CI_ROBUST,
    CI_SA,
    CI_SG,
    CI_SIZE,
    CI_USE_BARO,
    CI_WINDOW,
    I_BA,
    I_BG,
    I_PHI,
    L_C,
    L_DT,
    L_FB,
    L_FN,
    L_H,
    L_LAT,
    L_V,
    L_WB,
    LIN_SIZE,
    N_CHANNELS,
    N_NAV,
    _dcm,
    _lever_row,
    _lever_terms,
    _skew_into,
    apply_correction,
    build_F,
    build_h,
    build_transition,
    gnss_fix,
    omega_in_n,
)
from navhealth.estimation._smoother_kernels import (
    lag_chains_step,
    mbf_channel_step,
    mbf_time_step,
)
from navhealth.estimation._span_kernels import mechanize_span
from navhealth.estimation._ud_kernels import (
    bierman_update,
    innovation_variance,
    robust_weight,
    scalar_update,
    thornton_update,
    ud_diag,
)
from navhealth.kinematics._kernels import radii_nb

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
    t, dv, dth, nav0, epoch_k, epoch_t,
    gnss_ep, gnss_t, gnss_lat_deg, gnss_lon_deg, gnss_alt, gnss_vel, gnss_sig_pos, gnss_sig_vel,
    air_ep, air_t, air_alt, air_r, lever_b,
    ci, cf, U0, d0,
    rec_lin, rec_x, rec_nav, rec_est, rec_pdiag, rec_pprior, rec_lever,
    rec_nu, rec_rnom, rec_reff, rec_w, rec_alpha, rec_beta, rec_used, rec_tmeas,
    ckpt_U, ckpt_d, full_U, full_d,
):  # fmt: skip
    """Closed-loop forward pass: mechanization at IMU rate, U-D filter at epoch rate.

    Epoch i ends at time epoch_t[i], inside the interval (t[k-1], t[k]] of sample
    k = epoch_k[i] (epoch 0: k = 0 at t[0]); an epoch end between IMU samples splits that
    sample (:func:`_span_kernels.mechanize_span`). gnss_ep[m] / air_ep[m] is the epoch at
    which measurement m is processed (non-decreasing; E or more: never), normally the epoch
    at its own time; gnss_t / air_t are the times of validity, and a residual offset
    (lag = epoch_t[i] - t_meas, at most a few ms) is extrapolated with the INS velocity.
    At each epoch: time update with Phi_i (built from rec_lin[i]), then channels 0..6 in
    order (the latest measurement assigned to the epoch), then feedback of the estimate into
    the navigation solution and the sensor-error estimates, and reset x = 0.
    GNSS observations include the lever arm l (body): position C_nb l and velocity
    C_nb (omega_nb_b x l), omega_nb_b = omega_ib_b - C_bn omega_in_n with omega_ib_b the
    corrected rate of the IMU step that ends at the fix; rec_lever[i] = [C_nb l, C_nb
    (omega_nb_b x l)] is what build_h and the smoother use. A fix's position in radians and
    its variances come from :func:`_model_kernels.gnss_fix` (degrees and per-fix sigmas as
    the log holds them, sig arrays with 0 rows when it has none).
    rec_est holds the running sensor-error estimates (biases, scale factors, baro bias) after
    the epoch's feedback; rec_x the error-state estimate before the reset (x_{i|i}); rec_pprior
    the prior variances of the sensor-error states (columns as rec_est).
    full_U/full_d receive the posterior factors of every epoch when their first dimension is E
    (tests and consistency checks), and are ignored when it is 0.
    Returns (sa_at, sa_val): the prior inflations s_a != 1 that were applied, at flat index
    i * N_CHANNELS + j in ascending order (few or none on most flights, so they are not
    stored per epoch and channel).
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
    lever_n = np.zeros(6)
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
    hp = np.zeros(1)
    dv_s = np.zeros(3)
    dth_s = np.zeros(3)
    acc = np.zeros(9)
    w_ib = np.zeros(3)
    w_in = np.zeros(3)
    llh = np.zeros(3)
    r_g = np.zeros(6)
    sa_n = 0
    sa_at = np.zeros(64, dtype=np.int64)
    sa_val = np.zeros(64)
    k_prev = 0
    t_prev = epoch_t[0]
    for i in range(E):
        k_end = epoch_k[i]
        t_e = epoch_t[i]
        if i > 0:
            # ---- mechanize from t_prev to t_e with corrected increments ----
            for a in range(9):
                acc[a] = 0.0
            mechanize_span(
                nav, t, dv, dth, k_prev, t_prev, k_end, t_e, est, isa, isg, i == 1,
                dv_c, dth_c, dv_p, dth_p, hp, dv_s, dth_s, C, acc,
            )  # fmt: skip
            for a in range(3):
                w_ib[a] = dth_c[a] / hp[0]
            dte = t_e - t_prev
            lin = rec_lin[i]
            lin[L_DT] = dte
            lin[L_LAT] = nav[0]
            lin[L_H] = nav[2]
            for a in range(3):
                lin[L_V + a] = nav[3 + a]
                lin[L_FB + a] = acc[3 + a] / dte
                lin[L_WB + a] = acc[6 + a] / dte
            lin[L_FN] = acc[0] / dte
            lin[L_FN + 1] = acc[1] / dte
            lin[L_FN + 2] = acc[2] / dte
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
            for a in range(3):  # the rate of the first interval, which a split leaves alone
                w_ib[a] = dth[1, a] / (t[1] - t[0])
        # prior variances of the sensor-error states (P- - P+ is the variance of x_{i|i});
        # the navigation states' are not read by anyone
        ud_diag(U, d, pd)
        for a in range(n - N_NAV):
            rec_pprior[i, a] = pd[N_NAV + a]
        if ckpt > 0 and i % ckpt == 0:
            c_i = i // ckpt
            for a in range(n):
                ckpt_d[c_i, a] = d[a]
                for b in range(n):
                    ckpt_U[c_i, a, b] = U[a, b]
        # ---- observations assigned to this epoch (the latest one of each kind) ----
        for j in range(N_CHANNELS):
            avail[j] = False
        g_sel = -1
        while ig < gnss_ep.shape[0] and gnss_ep[ig] <= i:
            g_sel = ig
            ig += 1
        R_M, R_N = radii_nb(nav[0])
        omega_in_n(nav[0], nav[2], nav[3], nav[4], w_in)
        _lever_terms(C, w_ib, w_in, lever_b, lever_n)
        for a in range(6):
            rec_lever[i, a] = lever_n[a]
        rec_tmeas[i, 0] = np.nan
        rec_tmeas[i, 1] = np.nan
        if g_sel >= 0:
            gnss_fix(g_sel, gnss_lat_deg, gnss_lon_deg, gnss_alt, gnss_sig_pos, gnss_sig_vel,
                     ci, cf, llh, r_g)  # fmt: skip
            lag = t_e - gnss_t[g_sel]  # INS extrapolated back to the fix time (|lag| ~ 0)
            z[0] = (nav[0] - llh[0]) * (R_M + nav[2]) + lever_n[0] - nav[3] * lag
            z[1] = (nav[1] - llh[1]) * (R_N + nav[2]) * math.cos(nav[0])
            z[1] += lever_n[1] - nav[4] * lag
            z[2] = -(nav[2] - llh[2]) + lever_n[2] - nav[5] * lag
            for a in range(3):
                z[3 + a] = nav[3 + a] + lever_n[3 + a] - gnss_vel[g_sel, a]
            for j in range(6):
                rnom[j] = max(r_g[j], cf[CF_R_MIN])
                avail[j] = not (math.isnan(z[j]) or math.isnan(rnom[j]))
            rec_tmeas[i, 0] = gnss_t[g_sel]
        a_sel = -1
        while ia < air_ep.shape[0] and air_ep[ia] <= i:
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
            if s_a != 1.0:
                if sa_n == sa_at.shape[0]:  # grow the list of inflations (doubling)
                    at2 = np.zeros(2 * sa_n, dtype=np.int64)
                    val2 = np.zeros(2 * sa_n)
                    at2[:sa_n] = sa_at
                    val2[:sa_n] = sa_val
                    sa_at = at2
                    sa_val = val2
                sa_at[sa_n] = i * N_CHANNELS + j
                sa_val[sa_n] = s_a
                sa_n += 1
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
        t_prev = t_e
    return sa_at[:sa_n].copy(), sa_val[:sa_n].copy()


@numba.njit(cache=True)
def ins_smooth(
    rec_lin, rec_nu, rec_reff, sa_at, sa_val, rec_used, rec_lever, ci, cf, ckpt_U, ckpt_d,
    out_dx, out_dPdiag, out_blocks, block_start, lag_states, lag_step, lag_stride, out_lag,
):  # fmt: skip
    """Modified Bryson-Frazier smoother over the closed-loop record (ALGORITHMS 3.1).

    The covariance factors are not stored per epoch: each checkpoint segment is recomputed
    forward from its stored prior (the covariance recursion does not depend on the data), and
    the gains K_j are regenerated by the same Bierman updates, bit for bit, with the prior
    inflations (sa_at, sa_val: see :func:`ins_forward`) re-applied. Outputs:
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
        p_sa = np.searchsorted(sa_at, a0 * N_CHANNELS)  # first inflation of the segment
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
                key = i * N_CHANNELS + j
                while p_sa < sa_at.shape[0] and sa_at[p_sa] < key:
                    p_sa += 1  # (an inflation of an update that was then not used)
                if p_sa < sa_at.shape[0] and sa_at[p_sa] == key:
                    for k in range(n):
                        d[k] *= sa_val[p_sa]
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
