"""Flight profiles (transport, fast jet, helicopter): requirements and kinematic consistency.

The consistency check is independent of both the simulator and the package's mechanization:
a plain strapdown written here (rotation-vector attitude update with the two-sample coning
term, velocity with the rotation and two-sample sculling terms, nav-frame rotation at the
interval start, trapezoidal position) integrates the profile's ideal IMU increments over 60 s
from the true state and must land on the true position and velocity. A profile whose
increments, attitude or velocity disagree with each other (a wrong sign of a rate, a missing
earth-rate term, a half-sample time shift) fails the bounds by orders of magnitude (last test).

Bounds (60 s, 100 Hz increments): position 0.02 m and velocity 1 mm/s (measured: at most
6.4 mm and 0.25 mm/s over the windows below); in the fast jet's aileron rolls (peak 135 deg/s)
the plain strapdown's own second-order algorithm error dominates (measured 0.097 m,
1.8 mm/s at 100 Hz, 0.024 m at 200 Hz, 0.006 m at 400 Hz), so there the test asks for that
convergence: halving the IMU interval divides the error by 3-5 (4 for a consistent
trajectory under a second-order algorithm; an inconsistent one stalls at its own error).
"""

from __future__ import annotations

import numpy as np
import pytest

from navhealth.kinematics.earth import earth_rate_n, normal_gravity, radii, transport_rate_n
from navhealth.kinematics.rotations import quat_to_dcm
from navhealth.simulation.flight_profiles import PROFILES, profile_flight
from navhealth.simulation.trajectory import PHASES, Trajectory

POS_BOUND_M = 0.02
VEL_BOUND_MPS = 1e-3
ROLL_POS_BOUND_M = 0.2
ROLL_VEL_BOUND_MPS = 4e-3
WINDOW_S = 60.0


def _skew(w: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    z = np.zeros(w.shape[:-1])
    x, y, c = w[..., 0], w[..., 1], w[..., 2]
    return np.stack(
        [np.stack([z, -c, y], -1), np.stack([c, z, -x], -1), np.stack([-y, x, z], -1)], -2
    )


def _expm(phi: np.ndarray) -> np.ndarray:
    """Rodrigues, vectorised: exp of the skew matrices of rotation vectors (..., 3)."""
    a = np.linalg.norm(phi, axis=-1)[..., None, None]
    S = _skew(phi)
    small = a < 1e-8
    a = np.where(small, 1.0, a)
    s1 = np.where(small, 1.0, np.sin(a) / a)
    s2 = np.where(small, 0.5, (1.0 - np.cos(a)) / a**2)
    return np.eye(3) + s1 * S + s2 * (S @ S)


def _strapdown(tr: Trajectory, k0: int, k1: int, dv: np.ndarray, dth: np.ndarray):
    """Integrate increments k0+1..k1 from the true state at k0; returns lat, lon, h, v_n.

    The earth terms (earth rate, transport rate, gravity, radii) are taken along the true
    trajectory at each interval's start: they vary so slowly that the state error of the
    integration changes them by far less than the bounds.
    """
    dt = 1.0 / tr.imu_hz
    ks = np.arange(k0 + 1, k1 + 1)
    lat_t, h_t, v_t = tr.lat[ks - 1], tr.h[ks - 1], tr.v_n[ks - 1]
    w_ie = earth_rate_n(lat_t)
    w_en = transport_rate_n(lat_t, h_t, v_t)
    zeta = (w_ie + w_en) * dt
    cor = 2.0 * w_ie + w_en
    g = normal_gravity(lat_t, h_t)
    R_M, R_N = radii(lat_t)
    a, w = dth[ks], dv[ks]
    ap, wp = dth[ks - 1], dv[ks - 1]
    # two-sample coning and sculling, rotation term
    B = _expm(a + np.cross(ap, a) / 12.0)
    dv_b = w + 0.5 * np.cross(a, w) + (np.cross(ap, w) + np.cross(wp, a)) / 12.0
    Z = _expm(-zeta)
    Zh = np.eye(3) - 0.5 * _skew(zeta)
    lat, lon, h = float(tr.lat[k0]), float(tr.lon[k0]), float(tr.h[k0])
    v = tr.v_n[k0].copy()
    C = quat_to_dcm(tr.q_nb[k0])
    for j in range(ks.size):
        v_new = v + Zh[j] @ (C @ dv_b[j]) - np.cross(cor[j], v) * dt
        v_new[2] += g[j] * dt
        C = Z[j] @ C @ B[j]
        vm = 0.5 * (v + v_new)
        h -= vm[2] * dt
        lat += vm[0] / (R_M[j] + h) * dt
        lon += vm[1] / ((R_N[j] + h) * np.cos(lat)) * dt
        v = v_new
    return lat, lon, h, v


def _errors(tr: Trajectory, k0: int, dv=None, dth=None) -> tuple[float, float]:
    dv = tr.dv if dv is None else dv
    dth = tr.dtheta if dth is None else dth
    k1 = k0 + int(WINDOW_S * tr.imu_hz)
    lat, lon, h, v = _strapdown(tr, k0, k1, dv, dth)
    R_M, R_N = radii(np.array([tr.lat[k1]]))
    dn = (lat - tr.lat[k1]) * (R_M[0] + h)
    de = (lon - tr.lon[k1]) * (R_N[0] + h) * np.cos(lat)
    dd = -(h - tr.h[k1])
    return float(np.sqrt(dn * dn + de * de + dd * dd)), float(np.linalg.norm(v - tr.v_n[k1]))


@pytest.fixture(scope="module")
def jet() -> Trajectory:
    return profile_flight("fast-jet", 300.0, airborne=True, seed=2)


@pytest.fixture(scope="module")
def transport() -> Trajectory:
    return profile_flight("transport", 300.0, airborne=True, seed=2)


@pytest.fixture(scope="module")
def heli() -> Trajectory:
    return profile_flight("helicopter", 600.0, seed=2)


def _window_with(tr: Trajectory, name: str) -> int:
    """Start index of a 60 s window that begins 5 s before the first ``name`` segment."""
    (a, _), *_ = tr.phase_intervals(name)
    return int(max(1.0, min(a - 5.0, tr.duration_s - WINDOW_S - 1.0)) * tr.imu_hz)


def test_profiles_are_listed_and_their_phases_known() -> None:
    assert PROFILES == ("manoeuvring", "transport", "fast-jet", "helicopter")
    for tr in (profile_flight("fast-jet", 120.0, airborne=True, seed=5),):
        assert {s[0] for s in tr.segments} <= set(PHASES)
    with pytest.raises(ValueError, match="unknown flight profile"):
        profile_flight("glider", 600.0)
    with pytest.raises(ValueError, match="airborne=True"):
        profile_flight("transport", 600.0)


def test_transport_cruise_and_standard_rate_turns(transport: Trajectory) -> None:
    V = np.linalg.norm(transport.v_n, axis=1)
    assert abs(np.median(V) - 230.0) < 1.0
    (a, b), *_ = transport.phase_intervals("turn")
    k = int(0.5 * (a + b) * transport.imu_hz)
    rate = np.rad2deg(np.gradient(np.unwrap(transport.euler[:, 2]), 1.0 / transport.imu_hz))
    assert abs(abs(rate[k]) - 3.0) < 0.01  # standard rate mid-turn


def test_fast_jet_sustained_1_4_g_turns_and_rolls(jet: Trajectory) -> None:
    V = np.linalg.norm(jet.v_n, axis=1)
    assert abs(np.median(V) - 190.0) < 1.0
    (a, b), *_ = jet.phase_intervals("turn")
    k = int(0.5 * (a + b) * jet.imu_hz)
    assert abs(np.linalg.norm(jet.f_b[k]) / 9.80665 - 1.4) < 0.01  # load factor 1.4
    assert jet.phase_intervals("roll")
    assert np.rad2deg(np.abs(jet.omega_ib_b[:, 0])).max() > 100.0  # roll rate [deg/s]


def test_helicopter_hovers_and_vibrates(heli: Trajectory) -> None:
    (a, b), *_ = heli.phase_intervals("hover")
    k = slice(int(a * heli.imu_hz) + 1, int(b * heli.imu_hz))
    assert np.abs(np.linalg.norm(heli.v_n[k], axis=1)).max() < 0.03  # vibration only
    V = np.linalg.norm(heli.v_n, axis=1)
    assert abs(V.max() - 40.0) < 0.1
    # the rotor's 4/rev line (21.6 Hz) dominates the specific force spectrum in the hover
    f = heli.f_b[k, 2] - heli.f_b[k, 2].mean()
    spec = np.abs(np.fft.rfft(f))
    freq = np.fft.rfftfreq(f.size, 1.0 / heli.imu_hz)
    assert abs(freq[np.argmax(spec)] - 21.6) < 0.3
    # rotor stopped during the alignment: no vibration at all
    ((_, t_al),) = heli.phase_intervals("alignment")
    assert np.abs(np.diff(heli.f_b[: int(t_al * heli.imu_hz) - 1], axis=0)).max() < 1e-9


@pytest.mark.parametrize(
    ("name", "phase"),
    [
        ("transport", "turn"),
        ("fast-jet", "turn"),
        ("helicopter", "hover"),
        ("helicopter", "transition"),
        ("helicopter", "vertical"),
    ],
)
def test_increments_reintegrate_to_the_truth_over_60_s(
    name: str, phase: str, request: pytest.FixtureRequest
) -> None:
    tr = request.getfixturevalue({"transport": "transport", "fast-jet": "jet"}.get(name, "heli"))
    dp, dv = _errors(tr, _window_with(tr, phase))
    assert dp < POS_BOUND_M, f"{name}/{phase}: position error {dp:.4f} m over 60 s"
    assert dv < VEL_BOUND_MPS, f"{name}/{phase}: velocity error {dv:.2e} m/s over 60 s"


def test_aileron_roll_reintegrates_with_second_order_convergence(jet: Trajectory) -> None:
    dp, dv = _errors(jet, _window_with(jet, "roll"))
    assert dp < ROLL_POS_BOUND_M and dv < ROLL_VEL_BOUND_MPS, (dp, dv)
    fine = profile_flight("fast-jet", 160.0, airborne=True, seed=2, imu_hz=200.0)
    assert fine.phase_intervals("roll")[0] == jet.phase_intervals("roll")[0]
    dp2, dv2 = _errors(fine, _window_with(fine, "roll"))
    assert 3.0 < dp / dp2 < 5.0 and 3.0 < dv / dv2 < 5.0, (dp / dp2, dv / dv2)


def test_bounds_reject_inconsistent_increments(jet: Trajectory) -> None:
    """Plausible but wrong increments break the same bounds by an order of magnitude."""
    k0 = _window_with(jet, "turn")
    dt = 1.0 / jet.imu_hz
    # rates sampled at the interval ends (half-sample shift)
    dp, dv = _errors(jet, k0, jet.f_b * dt, jet.omega_ib_b * dt)
    assert dp > 10 * POS_BOUND_M and dv > 10 * VEL_BOUND_MPS
    # gyro increments without the earth rate
    C_bn = np.transpose(quat_to_dcm(jet.q_nb), (0, 2, 1))
    w_ie_b = np.einsum("kij,kj->ki", C_bn, earth_rate_n(jet.lat))
    dp, dv = _errors(jet, k0, None, jet.dtheta - w_ie_b * dt)
    assert dp > 10 * POS_BOUND_M and dv > 10 * VEL_BOUND_MPS
