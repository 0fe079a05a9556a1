"""Reference trajectory: flight plan, consistency of the state, ideal IMU increments.

Every check compares the trajectory with an independent answer: finite differences of its own
sampled state (5-point stencils), Simpson quadrature of the sampled rates, closed forms of the
stationary IMU, or the requirements of the issue (phases, bank >= 45 deg, bounds).
"""

from __future__ import annotations

import numpy as np
import pytest

from navhealth.kinematics.earth import OMEGA_IE, normal_gravity, radii
from navhealth.kinematics.rotations import quat_multiply, quat_to_dcm
from navhealth.simulation.trajectory import (
    MAX_DURATION_S,
    MIN_DURATION_S,
    PHASES,
    Trajectory,
    _imu,
    _Motion,
    _plan,
    reference_flight,
)

REQUIRED = {
    "alignment",
    "takeoff",
    "climb",
    "cruise",
    "turn",
    "s_turns",
    "climb_descent",
    "descent",
    "approach",
    "landing",
    "stop",
}


@pytest.fixture(scope="module")
def tr() -> Trajectory:
    return reference_flight(1200.0, seed=3)


@pytest.fixture(scope="module")
def short() -> Trajectory:
    return reference_flight(600.0, seed=11, imu_hz=50.0, heading0_deg=-120.0, h0_m=950.0)


def _d5(x: np.ndarray, k: np.ndarray, dt: float) -> np.ndarray:
    """Five-point central derivative of samples ``x`` at indices ``k`` (error O(dt^4))."""
    return (x[k - 2] - 8.0 * x[k - 1] + 8.0 * x[k + 1] - x[k + 2]) / (12.0 * dt)


def _flight_epochs(tr: Trajectory, n: int, seed: int) -> np.ndarray:
    """``n`` random epoch indices inside the flying part (away from the array ends)."""
    rng = np.random.default_rng(seed)
    ((a, _),) = tr.phase_intervals("takeoff")
    ((_, b),) = tr.phase_intervals("landing")
    return np.sort(rng.integers(int(a * tr.imu_hz) + 3, int(b * tr.imu_hz) - 3, n))


# ---------------------------------------------------------------------------- flight plan


@pytest.mark.parametrize("duration, seed", [(600.0, 0), (600.0, 7), (3600.0, 1), (36000.0, 2)])
def test_plan_has_all_phases_and_covers_the_flight(duration: float, seed: int) -> None:
    seg = _plan(duration, 0.3, seed).segments  # the plan alone: cheap even for 10 h
    names = [s[0] for s in seg]
    assert REQUIRED <= set(names) and set(names) <= set(PHASES)
    assert names[:3] == ["alignment", "takeoff", "climb"]
    assert names[-4:] == ["descent", "approach", "landing", "stop"]
    assert seg[0][1] == 0.0 and seg[-1][2] == duration
    starts, ends = np.array([s[1] for s in seg]), np.array([s[2] for s in seg])
    np.testing.assert_allclose(starts[1:], ends[:-1], atol=1e-9)  # contiguous
    assert np.all(ends > starts)
    assert 60.0 <= seg[0][2] <= 120.0  # alignment length
    assert seg[-1][2] - seg[-1][1] >= 29.0  # stationary end


def test_trajectory_shapes_and_time_grid(tr: Trajectory) -> None:
    N = len(tr)
    assert N == 120001 and tr.t[0] == 0.0 and tr.duration_s == pytest.approx(1200.0)
    np.testing.assert_allclose(np.diff(tr.t), 0.01, rtol=1e-9)
    for name in ("lat", "lon", "h"):
        assert getattr(tr, name).shape == (N,)
    for name in ("v_n", "dv", "dtheta", "f_b", "omega_ib_b", "euler"):
        assert getattr(tr, name).shape == (N, 3)
    assert tr.q_nb.shape == (N, 4)
    np.testing.assert_allclose(np.linalg.norm(tr.q_nb, axis=1), 1.0, atol=1e-14)
    assert all(np.all(np.isfinite(getattr(tr, f))) for f in ("lat", "lon", "h", "dv", "dtheta"))


def test_start_state_and_segments_of_the_trajectory(short: Trajectory) -> None:
    assert short.lat[0] == pytest.approx(np.deg2rad(55.75), abs=1e-15)
    assert short.lon[0] == pytest.approx(np.deg2rad(37.6), abs=1e-15)
    assert short.h[0] == 950.0
    np.testing.assert_allclose(np.rad2deg(short.euler[0]), [0.0, 0.0, -120.0], atol=1e-12)
    assert REQUIRED <= {s[0] for s in short.segments}
    assert short.segments[-1][2] == pytest.approx(600.0)
    # lands back at the start height, within a few metres
    assert abs(short.h[-1] - 950.0) < 5.0
    with pytest.raises(ValueError, match="unknown phase"):
        short.phase_intervals("barrel_roll")


def test_bank_reaches_45_deg_and_turns_have_several_rates() -> None:
    tr = reference_flight(3600.0, seed=5)
    roll = np.rad2deg(tr.euler[:, 0])
    in_turn = np.zeros(len(tr), bool)
    peaks = []
    for a, b in tr.phase_intervals("turn"):
        m = (tr.t >= a) & (tr.t <= b)
        in_turn |= m
        peaks.append(np.abs(roll[m]).max())
    assert max(peaks) >= 45.0
    assert len(np.unique(np.round(peaks))) >= 3  # several turn rates
    assert np.abs(roll[~in_turn & (np.abs(roll) > 36.0)]).size == 0  # steep banks only in turns
    # right and left turns, each by at least 30 deg
    psi = np.unwrap(tr.euler[:, 2])
    turned = np.rad2deg(
        [psi[int(b * 100)] - psi[int(a * 100)] for a, b in tr.phase_intervals("turn")]
    )
    assert turned.max() > 30.0 and turned.min() < -30.0 and np.abs(turned).min() > 29.0
    # climbs and descents in cruise, then the descent to land
    vd = tr.v_n[:, 2]
    for a, b in tr.phase_intervals("climb_descent"):
        m = (tr.t >= a) & (tr.t <= b)
        assert vd[m].min() < -3.0 and vd[m].max() > 3.0


def test_seed_reproduces_and_changes_the_flight() -> None:
    a = reference_flight(600.0, seed=42)
    b = reference_flight(600.0, seed=42)
    c = reference_flight(600.0, seed=43)
    assert a.segments == b.segments
    for f in ("lat", "lon", "h", "v_n", "q_nb", "dv", "dtheta"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert a.segments != c.segments
    assert np.abs(a.lat - c.lat).max() > 1e-4


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"duration_s": MIN_DURATION_S - 1.0}, "duration_s"),
        ({"duration_s": MAX_DURATION_S + 1.0}, "duration_s"),
        ({"duration_s": float("nan")}, "duration_s"),
        ({"duration_s": 1200.0, "imu_hz": 5.0}, "imu_hz"),
        ({"duration_s": 1200.0, "lat0_deg": 80.0}, "lat0_deg"),
        ({"duration_s": 1200.0, "h0_m": 9000.0}, "h0_m"),
        ({"duration_s": 1200.0, "heading0_deg": float("inf")}, "finite"),
    ],
)
def test_invalid_arguments_raise(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        reference_flight(**kwargs)


# ------------------------------------------------------------------- stationary segments


def test_stationary_segments_measure_gravity_and_earth_rate(tr: Trajectory) -> None:
    dt = 0.01
    for name in ("alignment", "stop"):
        ((a, b),) = tr.phase_intervals(name)
        k = np.flatnonzero((tr.t >= a + 1.0) & (tr.t <= b))
        assert np.all(tr.v_n[k] == 0.0)
        assert np.all(tr.q_nb[k] == tr.q_nb[k[0]])
        assert np.ptp(tr.lat[k]) == 0.0 and np.ptp(tr.h[k]) == 0.0
        C_nb = quat_to_dcm(tr.q_nb[k[0]])
        lat, h = tr.lat[k[0]], tr.h[k[0]]
        # f_n = -g_n: |dv| = gamma dt straight up; omega_ie_n = W [cos lat, 0, -sin lat]
        f_n = tr.dv[k] @ C_nb.T / dt
        f_ref = np.array([0.0, 0.0, -float(normal_gravity(lat, h))])
        np.testing.assert_allclose(f_n, np.tile(f_ref, (k.size, 1)), atol=1e-12)
        w_n = tr.dtheta[k] @ C_nb.T / dt
        w_ref = OMEGA_IE * np.array([np.cos(lat), 0.0, -np.sin(lat)])
        np.testing.assert_allclose(w_n, np.tile(w_ref, (k.size, 1)), atol=1e-17)
    # row 0 covers (-dt, 0]: stationary too
    np.testing.assert_allclose(tr.dv[0], tr.dv[1], atol=1e-15)
    # |f| against Somigliana with the published TR8350.2 constants (k, e^2) and the free-air
    # gradient 3.086e-6 s^-2 (first order in h, good to ~1e-7 m/s^2 at 180 m)
    s2 = np.sin(tr.lat[0]) ** 2
    gamma = 9.7803253359 * (1 + 0.00193185265241 * s2) / np.sqrt(1 - 0.00669437999013 * s2)
    gamma -= 3.086e-6 * tr.h[0]
    assert np.linalg.norm(tr.dv[0]) / dt == pytest.approx(gamma, abs=1e-6)


# ------------------------------------------------------------- consistency of the state


def test_velocity_is_the_derivative_of_position(tr: Trajectory) -> None:
    k = _flight_epochs(tr, 400, seed=1)
    dt = 0.01
    R_M, R_N = radii(tr.lat[k])
    h = tr.h[k]
    v_fd = np.stack(
        [
            _d5(tr.lat, k, dt) * (R_M + h),
            _d5(tr.lon, k, dt) * (R_N + h) * np.cos(tr.lat[k]),
            -_d5(tr.h, k, dt),
        ],
        axis=1,
    )
    np.testing.assert_allclose(v_fd, tr.v_n[k], atol=2e-6)
    assert np.abs(tr.v_n[k]).max() > 50.0  # the sample is in flight


def test_specific_force_and_rate_agree_with_the_motion(tr: Trajectory) -> None:
    """dv_n/dt = C_nb f_b - (2 w_ie + w_en) x v_n + g_n and dq/dt = q (0, w_nb_b) / 2."""
    k = _flight_epochs(tr, 400, seed=2)
    dt = 0.01
    lat, h, v = tr.lat[k], tr.h[k], tr.v_n[k]
    R_M, R_N = radii(lat)
    W = OMEGA_IE
    w_ie = np.stack([W * np.cos(lat), 0 * lat, -W * np.sin(lat)], axis=1)
    w_en = np.stack(
        [v[:, 1] / (R_N + h), -v[:, 0] / (R_M + h), -v[:, 1] * np.tan(lat) / (R_N + h)], axis=1
    )
    C_nb = quat_to_dcm(tr.q_nb[k])
    g_n = np.zeros_like(v)
    g_n[:, 2] = normal_gravity(lat, h)
    vdot = np.einsum("kij,kj->ki", C_nb, tr.f_b[k]) - np.cross(2 * w_ie + w_en, v) + g_n
    np.testing.assert_allclose(vdot, _d5(tr.v_n, k, dt), atol=1e-6)
    # body rate relative to NED, then the quaternion kinematics
    w_nb = tr.omega_ib_b[k] - np.einsum("kji,kj->ki", C_nb, w_ie + w_en)
    qdot = 0.5 * quat_multiply(tr.q_nb[k], np.concatenate([0 * lat[:, None], w_nb], axis=1))
    # the stored quaternion has q0 >= 0 and never flips sign in a 4-sample stencil here
    q = tr.q_nb
    np.testing.assert_allclose(qdot, _d5(q, k, dt), atol=1e-8)
    assert np.abs(w_nb).max() > 0.02  # the sample includes manoeuvres


def test_increments_are_interval_integrals_of_the_rates(tr: Trajectory) -> None:
    """Sums of increments over 1 s equal Simpson's rule on the sampled f_b, omega_ib_b.

    This also pins the time tag: dv[k] covers (t[k-1], t[k]]; a one-sample shift would
    differ by (f(b) - f(a)) dt, orders of magnitude above the tolerance.
    """
    rng = np.random.default_rng(3)
    starts = rng.integers(12000, 110000, 40)
    w = np.ones(101)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    w *= 0.01 / 3.0
    for s in starts:
        window = slice(s, s + 101)
        for inc, rate, tol in ((tr.dv, tr.f_b, 1e-8), (tr.dtheta, tr.omega_ib_b, 2e-10)):
            np.testing.assert_allclose(
                inc[s + 1 : s + 101].sum(axis=0), w @ rate[window], rtol=0, atol=tol
            )


def test_increments_match_brute_force_quadrature_at_knots(tr: Trajectory) -> None:
    """Each increment equals a 20-point Gauss-Legendre integral of the continuous rates.

    Checked on the intervals around profile knots (where the integrands change shape) and
    at random epochs; the rates come from the module's continuous kinematics, whose physics
    the finite-difference tests above check.
    """
    heading0 = np.deg2rad(30.0)
    motion = _Motion(_plan(1200.0, heading0, 3), 1200.0, 100.0, heading0)
    knots = np.concatenate([p.knots for p in (motion.V, motion.gamma, motion.r, motion.alpha)])
    kk = np.round(knots[(knots > 1.0) & (knots < 1199.0)] * 100.0).astype(int)
    k = np.unique(np.concatenate([kk - 1, kk, kk + 1, _flight_epochs(tr, 200, seed=4)]))
    x, wg = np.polynomial.legendre.leggauss(20)
    frac = np.tile(0.5 * (1.0 + x), k.size)
    kn = np.repeat(k, x.size)
    tn = tr.t[kn] - 0.01 + 0.01 * frac
    lat = tr.lat[kn - 1] + (tr.lat[kn] - tr.lat[kn - 1]) * frac
    h = tr.h[kn - 1] + (tr.h[kn] - tr.h[kn - 1]) * frac
    f_b, w_ib = _imu(motion.full(tn), lat, h)
    dv = 0.005 * np.einsum("kij,j->ki", f_b.reshape(k.size, x.size, 3).transpose(0, 2, 1), wg)
    dth = 0.005 * np.einsum("kij,j->ki", w_ib.reshape(k.size, x.size, 3).transpose(0, 2, 1), wg)
    np.testing.assert_allclose(tr.dv[k], dv, rtol=0, atol=1e-14)
    np.testing.assert_allclose(tr.dtheta[k], dth, rtol=0, atol=1e-16)
    assert np.abs(np.diff(tr.omega_ib_b[k], axis=0)).max() > 1e-3  # rates do vary here
