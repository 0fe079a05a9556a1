"""The forward record's compact parts (issue 13): what they replace is reproduced exactly.

* GNSS fixes are converted per fix in the kernel (``_model_kernels.gnss_fix``) instead of
  whole-flight arrays built in ``run_forward``; the reference here is the former numpy code.
* Prior inflations are a list (``sa_at``, ``sa_val``), with ``s_a`` the dense view.
* The prior variances are kept for the sensor-error states only (``P_prior_sensor_diag``).
"""

from __future__ import annotations

import numpy as np
import pytest

from navhealth.estimation import FilterOptions, run_forward, smooth
from navhealth.estimation import _ins_kernels as K
from navhealth.estimation.forward import _config
from navhealth.estimation.ins_model import StateLayout
from navhealth.sensor_model import default_model
from navhealth.simulation import simulate_flight


def _former_gnss_arrays(lat, lon, alt, sig_pos, sig_vel, model, floor):
    """run_forward's GNSS preparation before issue 13 (the reference path)."""
    llh = np.column_stack([np.radians(lat), np.radians(lon), alt])
    r_g = np.empty((len(lat), 6))
    r_g[:, :3] = np.square(model.gnss.pos_sigma_m)
    r_g[:, 3:] = np.square(model.gnss.vel_sigma_mps)
    if sig_pos is not None and sig_vel is not None:
        r_log = np.column_stack([sig_pos, sig_vel]) ** 2
        r_g = np.maximum(r_log, r_g) if floor else r_log
    return llh, r_g


@pytest.mark.parametrize("sigmas", [True, False])
@pytest.mark.parametrize("floor", [False, True])
def test_gnss_fix_equals_the_former_numpy_preparation(sigmas, floor):
    rng = np.random.default_rng(7)
    G = 2000
    lat = rng.uniform(-89.9, 89.9, G)
    lon = rng.uniform(-180.0, 180.0, G)
    alt = rng.uniform(-100.0, 12000.0, G)
    # per-fix sigmas below and above the model's (1.5-5 m, 0.05-0.2 m/s), some NaN
    sig_pos = rng.uniform(0.01, 10.0, (G, 3))
    sig_vel = rng.uniform(0.001, 0.5, (G, 3))
    sig_pos[rng.random((G, 3)) < 0.02] = np.nan
    sig_vel[rng.random((G, 3)) < 0.02] = np.nan
    if not sigmas:
        sig_pos = sig_vel = None
    model = default_model()
    options = FilterOptions(gnss_sigma_floor=floor)
    ci, cf = _config(model, StateLayout(), options, False)
    llh_ref, r_ref = _former_gnss_arrays(lat, lon, alt, sig_pos, sig_vel, model, floor)
    empty = np.zeros((0, 3))
    sp = empty if sig_pos is None else sig_pos
    sv = empty if sig_vel is None else sig_vel
    llh, r = np.zeros(3), np.zeros(6)
    for g in range(G):
        K.gnss_fix(g, lat, lon, alt, sp, sv, ci, cf, llh, r)
        # bit for bit, NaN where the reference has NaN
        assert np.array_equal(llh, llh_ref[g]), g
        assert np.array_equal(r, r_ref[g], equal_nan=True), (g, r, r_ref[g])
    if floor and sigmas:
        assert np.any(r_ref[:, :3] == np.square(model.gnss.pos_sigma_m))  # the floor acted


@pytest.fixture(scope="module")
def inflating():
    """A 10-min flight whose 2000-sigma accelerometer ramp inflates most velocity priors."""
    log = simulate_flight(duration_s=600.0, seed=9, faults=["accel_x:ramp:100:2000sigma"])
    return log, default_model()


def test_inflation_list_and_its_dense_view(inflating):
    log, model = inflating
    rec = run_forward(log, model, FilterOptions(scale_factors=True))
    assert rec.sa_at.size > 1000  # grown well past the kernel's initial 64 entries
    assert rec.sa_at.dtype == np.int64 and np.all(np.diff(rec.sa_at) > 0)
    assert np.all(rec.sa_val > 1.0)
    s_a = rec.s_a
    assert s_a.shape == (rec.n_epochs, 7) and s_a.dtype == np.float64
    hit = np.zeros(s_a.shape, bool)
    hit.reshape(-1)[rec.sa_at] = True
    assert np.all(s_a[~hit] == 1.0) and np.array_equal(s_a[hit], rec.sa_val)
    assert np.all(rec.used[hit] == 1)
    assert set(np.unique(np.nonzero(hit)[1])) <= {3, 4, 5}  # only velocity updates inflate


def test_checkpoint_interval_does_not_change_the_smoother_with_inflations(inflating):
    """The smoother finds each segment's inflations in the list (checkpoint 1 vs 37 vs 200)."""
    log, model = inflating
    a = smooth(run_forward(log, model, FilterOptions(checkpoint=1)))
    for ck in (37, 200):
        b = smooth(run_forward(log, model, FilterOptions(checkpoint=ck)))
        assert b.record.sa_at.size > 1000
        np.testing.assert_allclose(a.d, b.d, rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(a.dP_diag, b.dP_diag, rtol=2**-23, atol=1e-300)


def test_prior_variances_of_the_sensor_states():
    """P_prior_sensor_diag: diag P_{i|i-1} of states 9.. (epoch 0: the initial variances; the
    updates only reduce them; the full posterior factors give the same prior one step on)."""
    log = simulate_flight(duration_s=600.0, seed=12)
    model = default_model()
    rec = run_forward(log, model, FilterOptions(scale_factors=True, keep_covariance=True))
    n = rec.layout.n
    assert rec.P_prior_sensor_diag.shape == (rec.n_epochs, n - 9)
    assert rec.P_prior_sensor_diag.dtype == np.float32
    np.testing.assert_array_equal(rec.P_prior_sensor_diag[0], rec.ckpt_d[0][9:].astype(np.float32))
    assert np.all(rec.P_prior_sensor_diag >= rec.P_diag[:, 9:])
    # the checkpoints hold the prior factors: their diagonal is the recorded prior variance
    ck = rec.options.checkpoint
    for c in range(1, rec.ckpt_U.shape[0]):
        U, d = rec.ckpt_U[c], rec.ckpt_d[c]
        p = np.einsum("kj,kj,j->k", U, U, d)[9:]
        np.testing.assert_allclose(rec.P_prior_sensor_diag[c * ck], p, rtol=2**-23)
