"""The INS/GNSS error-state filter and its smoother on simulated flights (issue 3 acceptance).

Fast cases on short seeded flights; the Monte-Carlo figures live in ``make validate``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.stats import chi2

from navhealth.estimation import (
    FilterOptions,
    bierman_update,
    run_forward,
    smooth,
    smooth_mbf_arrays,
)
from navhealth.estimation.consistency import nees, true_state
from navhealth.estimation.ins_model import StateLayout, transition_matrix
from navhealth.kinematics.strapdown import mechanize
from navhealth.sensor_model import SENSORS, default_model
from navhealth.simulation import reference_flight, simulate_flight

GAMMA2 = 1.0 + 3.0 * np.sqrt(2.0)


@pytest.fixture(scope="module")
def flights():
    """Two healthy 20-min flights flown with the true model, with their records."""
    model = default_model()
    out = []
    for seed in (101, 202):
        log = simulate_flight(duration_s=1200.0, seed=seed, with_truth=True)
        rec = run_forward(log, model, FilterOptions(keep_covariance=True))
        out.append((log, rec, smooth(rec)))
    return out


def test_error_model_predicts_mechanization_error_growth():
    """Phi from the error model propagates a perturbation as the nonlinear mechanization does.

    Independent reference: two strapdown integrations of the same ideal increments, one from
    the true state and one from a perturbed state with biased sensors; their difference,
    expressed in state coordinates, must match the product of the epochs' Phi matrices.
    """
    traj = reference_flight(600.0, seed=4)
    k0, steps, per = 30000, 10, 10  # start in the air, 10 epochs of 0.1 s
    sl = slice(k0, k0 + steps * per + 1)
    t, dv, dth = traj.t[sl], traj.dv[sl], traj.dtheta[sl]
    q0 = traj.q_nb[k0]
    true = mechanize(t, dv, dth, lat0=traj.lat[k0], lon0=traj.lon[k0], h0=traj.h[k0],
                     v_n0=traj.v_n[k0], q_nb0=q0)  # fmt: skip
    # perturbation in state coordinates: dr, dv, phi, ba (true - est), bg
    x0 = np.array([4.0, -3.0, 2.0, 0.3, -0.2, 0.1, 4e-4, -3e-4, 8e-4, 2e-3, -1e-3, 3e-3,
                   2e-5, -1e-5, 3e-5])  # fmt: skip
    from navhealth.estimation._ins_kernels import apply_correction

    nav_p = np.concatenate([[traj.lat[k0], traj.lon[k0], traj.h[k0]], traj.v_n[k0], q0])
    apply_correction(nav_p, -x0)  # computed = true + error
    dtk = np.diff(t, prepend=t[0] - 0.01)
    pert = mechanize(t, dv + x0[9:12] * dtk[:, None], dth + x0[12:15] * dtk[:, None],
                     lat0=nav_p[0], lon0=nav_p[1], h0=nav_p[2], v_n0=nav_p[3:6],
                     q_nb0=nav_p[6:10])  # fmt: skip
    layout = StateLayout()
    model = default_model()
    from navhealth.estimation.forward import _config

    cfg = _config(model, layout, FilterOptions(), False)
    x = x0.copy()
    from navhealth.kinematics.rotations import quat_to_dcm

    for e in range(steps):
        a, b = e * per, (e + 1) * per
        C = quat_to_dcm(true.q_nb[a + 1 : b + 1])
        f_n = np.einsum("kij,kj->i", C, dv[a + 1 : b + 1]) / 0.1
        lin = np.zeros(24)
        lin[0], lin[1], lin[2] = 0.1, true.lat[b], true.h[b]
        lin[3:6] = true.v_n[b]
        lin[6:9] = f_n
        lin[9:18] = quat_to_dcm(true.q_nb[b]).ravel()
        lin[18:21] = dv[a + 1 : b + 1].sum(0) / 0.1
        lin[21:24] = dth[a + 1 : b + 1].sum(0) / 0.1
        _, Phi, _, _ = transition_matrix(lin, layout, cfg)
        x = Phi @ x
    from navhealth.flightlog.log import Truth

    end = len(t) - 1
    truth = Truth(t=t[[end]], lat_deg=np.degrees(true.lat[[end]]),
                  lon_deg=np.degrees(true.lon[[end]]), alt_m=true.h[[end]],
                  v_n=true.v_n[[end]], euler_deg=np.degrees(true.euler[[end]]),
                  accel_err=np.zeros((1, 3)), gyro_err=np.zeros((1, 3)))  # fmt: skip
    nav_end = np.concatenate([[pert.lat[end], pert.lon[end], pert.h[end]], pert.v_n[end],
                              pert.q_nb[end]])[None]  # fmt: skip
    actual = true_state(nav_end, np.zeros((1, 6)), truth, np.array([0]))[0, :9]
    predicted = x[:9]
    scale = np.array([1, 1, 1, 0.1, 0.1, 0.1, 1e-4, 1e-4, 1e-4])
    # nonlinear terms (phi^2 f, second-order attitude) are ~1e-3 of the linear growth
    np.testing.assert_allclose(actual / scale, predicted / scale, atol=0.02, rtol=0.01)
    # and the perturbation did grow: the check is not trivially satisfied by x = x0
    assert np.max(np.abs(predicted[3:6] - x0[3:6])) > 0.005


def test_innovations_are_consistent(flights):
    """Mean beta near 1 and gamma^2 exceedances near 2.2 % on each channel of healthy flights."""
    for _, rec, _ in flights:
        beta = rec.beta[:, :6]
        assert np.all(rec.used[1:, :6].sum(axis=0) > 10000)
        mean = np.nanmean(beta, axis=0)
        exceed = np.nanmean(np.where(np.isfinite(beta), beta > GAMMA2, np.nan), axis=0)
        # proportionally wider than the Monte-Carlo bounds [0.85, 1.2] and [0.01, 0.04]
        assert np.all((mean > 0.8) & (mean < 1.25)), mean
        assert np.all((exceed > 0.008) & (exceed < 0.045)), exceed


def test_nees_and_smoother_coverage(flights):
    """Average NEES of the 15 base states inside a (widened) chi-square band; 3-sigma coverage."""
    means, cover = [], []
    for log, rec, sm in flights:
        X = true_state(rec.nav, rec.est, log.truth, rec.k)
        sel = slice(100, None)  # skip the first 10 s of initial transient
        means.append(np.mean(nees(X[sel], rec.U_post[sel], rec.d_post[sel])))
        e_s = X + sm.d[:, :15]
        sig = np.sqrt(sm.P_smooth_diag[:, :15])
        cover.append(np.mean(np.abs(e_s[:-1]) <= 3.0 * sig[:-1] + 1e-15))
    avg = float(np.mean(means))
    # two flights: chi2(2 * 15) / 2 band, widened by 1.5x for the flights' time correlation
    lo, hi = chi2.ppf([0.025, 0.975], 30) / 2
    assert lo / 1.5 < avg < hi * 1.5, (avg, means)
    assert min(cover) >= 0.97, cover


def test_smoother_does_real_work(flights):
    """Smoothed position/velocity RMS <= 0.8 x filtered; well-observed GM states improve."""
    model = default_model()
    for log, rec, sm in flights:
        X = true_state(rec.nav, rec.est, log.truth, rec.k)
        e_f, e_s = X, X + sm.d[:, :15]
        rms = lambda e: np.sqrt(np.mean(e**2, axis=0))  # noqa: E731
        assert np.all(rms(e_s[:, 0:3]) <= 0.8 * rms(e_f[:, 0:3])), (rms(e_s), rms(e_f))
        assert np.all(rms(e_s[:, 3:6]) <= 0.8 * rms(e_f[:, 3:6]))
        prior = np.array([model.axis(s).bias_sigma for s in SENSORS])
        observed = np.mean(sm.P_smooth_diag[:, 9:15], axis=0) < 0.5 * prior**2
        assert observed.sum() >= 3, observed
        better = rms(e_s[:, 9:15]) < rms(e_f[:, 9:15])
        assert np.all(better[observed]), (rms(e_s[:, 9:15]), rms(e_f[:, 9:15]), observed)


def _truncate(rec, E, start=0):
    """The record of epochs start .. start + E - 1 (checkpoint interval 1)."""
    fields = {}
    for f in dataclasses.fields(rec):
        v = getattr(rec, f.name)
        if f.name in ("sa_at", "sa_val"):  # the inflations' list, by flat index i * 7 + j
            keep = (rec.sa_at >= start * 7) & (rec.sa_at < (start + E) * 7)
            v = v[keep] - start * 7 if f.name == "sa_at" else v[keep]
        elif isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == rec.n_epochs:
            v = v[start : start + E].copy()
        fields[f.name] = v
    return type(rec)(**fields)


@pytest.mark.parametrize("timing", ["aligned", "async_lever", "inflating"])
def test_closed_loop_smoother_equals_generic_mbf(timing):
    """The recompute-from-checkpoint INS smoother equals the generic, separately tested mBF.

    The generic smoother gets every epoch's posterior factors, gains and Phi explicitly,
    rebuilt here by replaying the recorded updates through the public Bierman wrapper.
    ``async_lever``: fixes between IMU samples at 20 Hz with jitter and a 10 m lever arm, on
    the 400 epochs around the flight's fastest rotation (the lever velocity rows matter).
    ``inflating``: a 2000-sigma accelerometer ramp makes the filter inflate its prior at most
    velocity updates (thousands of entries in the record's list of inflations, which the
    kernel grows as it goes), on the 400 epochs from just before the first one.
    """
    model = default_model()
    start = 0
    if timing == "aligned":
        log = simulate_flight(duration_s=600.0, seed=9)
    elif timing == "inflating":
        log = simulate_flight(duration_s=600.0, seed=9, faults=["accel_x:ramp:100:2000sigma"])
    else:
        log = simulate_flight(duration_s=600.0, seed=9, gnss_hz=20.0, gnss_phase_s=0.0137,
                              gnss_jitter_s=0.002, lever_arm_m=(10.0, 1.0, -2.0))  # fmt: skip
    rec = run_forward(log, model, FilterOptions(checkpoint=1, keep_covariance=True))
    if timing == "inflating":
        assert rec.sa_at.size > 1000
        start = int(rec.sa_at[0] // 7) - 20
    elif timing != "aligned":
        rate = np.linalg.norm(rec.lin[:, 21:24], axis=1)
        start = int(np.clip(np.argmax(rate) - 200, 0, rec.n_epochs - 400))
        assert np.abs(rec.lever_n[start : start + 400, 3:]).max() > 0.1  # m/s
    rec = _truncate(rec, 400, start)
    if timing == "inflating":
        assert 100 < rec.sa_at.size < 400 * 7 and np.all(rec.sa_val > 1.0)
    E, n = rec.x.shape
    m = 7
    layout = rec.layout
    cfg = (rec.ci, rec.cf)
    from navhealth.estimation._ins_kernels import build_h

    Phi = np.zeros((E, n, n))
    H = np.zeros((E, m, n))
    Kg = np.zeros((E, m, n))
    alpha = np.full((E, m), np.inf)
    U_post = np.zeros((E, n, n))
    d_post = np.zeros((E, n))
    s_a = rec.s_a  # (dense, built on access)
    for i in range(E):
        if i + 1 < E:
            Phi[i] = transition_matrix(rec.lin[i + 1], layout, cfg)[1]
        else:
            Phi[i] = np.eye(n)
        U, d = rec.ckpt_U[i].copy(), rec.ckpt_d[i].copy()
        for j in range(m):
            build_h(j, rec.lever_n[i], rec.ci, H[i, j])
            if not rec.used[i, j]:
                continue
            d = d * s_a[i, j]
            up = bierman_update(np.zeros(n), U, d, H[i, j], rec.r_eff[i, j], 0.0)
            U, d, Kg[i, j], alpha[i, j] = up.U, up.d, up.K, up.alpha
        U_post[i], d_post[i] = U, d
    np.testing.assert_allclose(d_post, rec.d_post, rtol=1e-12)
    ref = smooth_mbf_arrays(rec.x, U_post, d_post, Phi, H, np.nan_to_num(rec.nu), alpha, Kg,
                            rec.used.astype(bool), eps_t=0.01, full=False)  # fmt: skip
    sm = smooth(rec)
    scale = np.sqrt(rec.P_diag)
    np.testing.assert_allclose(sm.d / scale, ref.d / scale, atol=1e-9)
    # diag Delta P is stored in float32: one rounding, 2^-23 relative at most
    np.testing.assert_allclose(sm.dP_diag / rec.P_diag, ref.dP_diag / rec.P_diag, atol=2**-23)


def test_checkpoint_interval_does_not_change_the_smoother():
    """Recomputing covariances from checkpoints is exact, whatever the interval."""
    log = simulate_flight(duration_s=600.0, seed=12)
    model = default_model()
    a = smooth(run_forward(log, model, FilterOptions(checkpoint=1)))
    b = smooth(run_forward(log, model, FilterOptions(checkpoint=37)))
    np.testing.assert_allclose(a.d, b.d, rtol=1e-12, atol=1e-300)
    # float32 storage: values within 1e-12 may still round to neighbouring floats
    np.testing.assert_allclose(a.dP_diag, b.dP_diag, rtol=2**-23, atol=1e-300)


def test_huber_weighting_parries_gnss_outliers():
    """With GNSS outliers, the Huber filter's position error is smaller than the plain KF's."""
    log = simulate_flight(duration_s=600.0, seed=21, with_truth=True, gnss_outlier_rate=0.01,
                          gnss_outlier_size_sigma=30.0)  # fmt: skip
    model = default_model()
    errs = {}
    for mode in ("none", "huber"):
        rec = run_forward(log, model, FilterOptions(robust=mode))
        X = true_state(rec.nav, rec.est, log.truth, rec.k)
        errs[mode] = np.sqrt(np.mean(X[:, 0:3] ** 2))
        if mode == "huber":
            w = rec.weight[:, :3][rec.used[:, :3] == 1]
            assert np.mean(w < 1) > 0.01  # the outliers were down-weighted
            assert np.nanmax(rec.beta[:, :3]) > 100  # and beta, with nominal r, still shows them
    assert errs["huber"] < 0.8 * errs["none"], errs
