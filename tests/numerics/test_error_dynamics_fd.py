"""The filter's error dynamics F / Phi against the nonlinear mechanization, term by term.

Independent check (issue 13 item 5): ten minutes of free-inertial propagation of the strapdown
mechanization on a manoeuvring trajectory, once from the true start and once from starts
perturbed by +-delta in each of the 21 error states of the scale-factor layout (sensor biases as
offsets added to the IMU increments, scale factors as gains on them). The central difference of
the two nonlinear runs, expressed in the filter's error convention (computed - true; dr in NED
metres, dr_d = -dh; C_true = (I + [phi x]) C_computed), must equal the product of the filter's
own transition matrices built from the nominal run (``build_transition``), block by block
(position, velocity, attitude) at every epoch.

No filter code computes the reference: the mechanization (``strapdown_step``) is the physics;
F is a linear model of it. The check has teeth: flipping the sign of any one coupling (Schuler,
Coriolis, gravity gradient, transport rate, earth rate, specific-force and sensor couplings)
makes some block miss by far more than the tolerance (test_each_coupling_is_checked).
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from navhealth.estimation import _ins_kernels as K
from navhealth.kinematics._kernels import (
    normal_gravity_dlat_nb,
    normal_gravity_nb,
    radii_nb,
    strapdown_step,
)
from navhealth.simulation.trajectory import reference_flight

IMU_HZ = 100.0
EPOCH = 10  # IMU samples per filter epoch (0.1 s, the filter's default)
#: the 21-state layout: the 15 base states, then accelerometer and gyro scale factors
N_STATES = 21
I_SA = 15
I_SG = 18
#: a perturbation per state: small enough for the response to be linear (the central
#: difference cancels the second-order terms), large enough to stay far above rounding
DELTAS = np.repeat([1.0, 0.01, 1e-5, 1e-4, 1e-7, 1e-5, 1e-5], 3)  # dr dv phi ba bg sa sg
#: largest relative miss per block accepted; measured 4.0e-3 at most (vertical channel, whose
#: instability amplifies the linearisation error) on this trajectory, while the mildest
#: mutation below (transport rate in F_phiphi) misses by 6.3e-2 and the others by 0.12-2.2
TOL = 0.01
BLOCKS = ("position", "velocity", "attitude")


@numba.njit(cache=True)
def _mechanize(nav, t, dv, dth, epoch, out_nav, out_lin):
    """Free-inertial run; nav at every epoch end, and the epoch's lin as the filter builds it
    (interval-mean f_n, f_b, omega_ib_b; end-of-interval state)."""
    C = np.zeros((3, 3))
    fn = np.zeros(3)
    fb = np.zeros(3)
    wb = np.zeros(3)
    out_nav[0] = nav
    t_ep = t[0]
    i = 0
    for k in range(1, t.shape[0]):
        strapdown_step(nav, dv[k], dth[k], dv[k - 1], dth[k - 1], t[k] - t[k - 1])
        K._dcm(nav, C)
        for a in range(3):
            fn[a] += C[a, 0] * dv[k, 0] + C[a, 1] * dv[k, 1] + C[a, 2] * dv[k, 2]
            fb[a] += dv[k, a]
            wb[a] += dth[k, a]
        if k % epoch == 0:
            i += 1
            out_nav[i] = nav
            dte = t[k] - t_ep
            t_ep = t[k]
            lin = out_lin[i]
            lin[K.L_DT] = dte
            lin[K.L_LAT] = nav[0]
            lin[K.L_H] = nav[2]
            for a in range(3):
                lin[K.L_V + a] = nav[3 + a]
                lin[K.L_FN + a] = fn[a] / dte
                lin[K.L_FB + a] = fb[a] / dte
                lin[K.L_WB + a] = wb[a] / dte
                for b in range(3):
                    lin[K.L_C + 3 * a + b] = C[a, b]
                fn[a] = 0.0
                fb[a] = 0.0
                wb[a] = 0.0


def _dcm(nav: np.ndarray) -> np.ndarray:
    C = np.zeros((3, 3))
    K._dcm(nav, C)
    return C


def _error(nav_p: np.ndarray, nav_n: np.ndarray) -> np.ndarray:
    """(E, 9) error states of run p relative to run n, in the filter's convention."""
    e = np.zeros((len(nav_n), 9))
    for i, (p, n) in enumerate(zip(nav_p, nav_n, strict=True)):
        R_M, R_N = radii_nb(n[0])
        e[i, 0] = (p[0] - n[0]) * (R_M + n[2])
        e[i, 1] = (p[1] - n[1]) * (R_N + n[2]) * math.cos(n[0])
        e[i, 2] = -(p[2] - n[2])
        e[i, 3:6] = p[3:6] - n[3:6]
        A = _dcm(n) @ _dcm(p).T  # C_nominal = (I + [phi x]) C_perturbed
        A = 0.5 * (A - A.T)
        e[i, 6:9] = (A[2, 1], A[0, 2], A[1, 0])
    return e


def finite_difference_responses() -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """The nominal run's lin per epoch, and each state's central-difference response."""
    tr = reference_flight(600.0, imu_hz=IMU_HZ, seed=11)
    t = np.asarray(tr.t, float)
    E = (len(t) - 1) // EPOCH + 1
    start = np.array([tr.lat[0], tr.lon[0], tr.h[0], *tr.v_n[0], *tr.q_nb[0]], float)

    def run(nav0, dv, dth, lin=None):
        nav = np.zeros((E, 10))
        _mechanize(nav0.copy(), t, dv, dth, EPOCH, nav, np.zeros((E, K.LIN_SIZE)) if lin is None
                   else lin)  # fmt: skip
        return nav

    lins = np.zeros((E, K.LIN_SIZE))
    nominal = run(start, tr.dv, tr.dtheta, lins)
    fd = {}
    for j in range(N_STATES):
        runs = []
        for sign in (1.0, -1.0):
            nav0, dv, dth = start.copy(), tr.dv, tr.dtheta
            if j < 9:
                x = np.zeros(N_STATES)
                x[j] = sign * DELTAS[j]
                K.apply_correction(nav0, -x)  # computed = true with error +x
            elif j < 12:
                dv = tr.dv.copy()
                dv[:, j - 9] += sign * DELTAS[j] / IMU_HZ  # accelerometer output offset
            elif j < I_SA:
                dth = tr.dtheta.copy()
                dth[:, j - 12] += sign * DELTAS[j] / IMU_HZ  # gyro output offset
            elif j < I_SG:
                dv = tr.dv.copy()
                dv[:, j - I_SA] *= 1.0 + sign * DELTAS[j]  # accelerometer scale factor
            else:
                dth = tr.dtheta.copy()
                dth[:, j - I_SG] *= 1.0 + sign * DELTAS[j]  # gyro scale factor
            runs.append(_error(run(nav0, dv, dth), nominal))
        fd[j] = 0.5 * (runs[0] - runs[1])
    return lins[1:], fd


@pytest.fixture(scope="module")
def responses():
    return finite_difference_responses()


def _config() -> tuple[np.ndarray, np.ndarray]:
    ci = np.zeros(K.CI_SIZE, dtype=np.int64)
    ci[K.CI_N] = N_STATES
    ci[K.CI_SA] = I_SA
    ci[K.CI_SG] = I_SG
    ci[K.CI_BARO] = -1
    cf = np.zeros(K.CF_SIZE)
    # constant biases over the ten minutes, as the perturbed runs have them
    cf[K.CF_TAU_A : K.CF_TAU_A + 3] = 1e15
    cf[K.CF_TAU_G : K.CF_TAU_G + 3] = 1e15
    cf[K.CF_SIG_A : K.CF_SIG_A + 6] = 1.0
    cf[K.CF_ND_A : K.CF_ND_A + 6] = 1.0
    return ci, cf


def _kernel_transitions(lins: np.ndarray) -> list[np.ndarray]:
    ci, cf = _config()
    n = N_STATES
    F, Phi, G, q = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n - 3)), np.zeros(n - 3)
    out = []
    for lin in lins:
        K.build_transition(lin, ci, cf, F, Phi, G, q)
        out.append(Phi.copy())
    return out


def _misses(fd: dict[int, np.ndarray], Phis: list[np.ndarray]) -> np.ndarray:
    """(21, 3) largest |predicted - finite difference| / largest |finite difference| per
    perturbed state and block, over all epochs (0 where the block does not respond)."""
    out = np.zeros((N_STATES, 3))
    for j in range(N_STATES):
        x = np.zeros(N_STATES)
        x[j] = DELTAS[j]
        pred = [x[:9].copy()]
        for P in Phis:
            x = P @ x
            pred.append(x[:9].copy())
        pred_a = np.array(pred)
        for b in range(3):
            ref = fd[j][:, 3 * b : 3 * b + 3]
            scale = np.abs(ref).max()
            if scale > 0.0:
                out[j, b] = np.abs(pred_a[:, 3 * b : 3 * b + 3] - ref).max() / scale
    return out


def test_transition_matches_the_mechanization(responses):
    lins, fd = responses
    miss = _misses(fd, _kernel_transitions(lins))
    bad = [(f"state {j}", BLOCKS[b], f"{miss[j, b]:.2e}") for j, b in np.argwhere(miss > TOL)]
    assert not bad, f"F/Phi departs from the mechanization beyond {TOL}: {bad}"


def _flip(rows, cols, part=None):
    """A mutation of F: the sign of F[rows, cols] (or of the part ``part(lin)`` of it)."""

    def mutate(F: np.ndarray, lin: np.ndarray) -> None:
        if part is None:
            F[rows, cols] = -F[rows, cols]
        else:
            F[rows, cols] -= 2.0 * part(lin)

    return mutate


W_IE = 7.292115e-5


def _sin_lat(lin):
    return math.sin(lin[K.L_LAT])


def _drop_gravity_latitude(F: np.ndarray, lin: np.ndarray) -> None:
    R_M, _ = radii_nb(lin[K.L_LAT])
    F[5, 0] -= normal_gravity_dlat_nb(lin[K.L_LAT], lin[K.L_H]) / (R_M + lin[K.L_H])


MUTATIONS = {
    "Schuler (phi from dv, 1/R)": _flip([6, 7], [4, 3]),
    "Coriolis 2 w_ie sin(lat) in F_vv": _flip(
        [3, 4], [4, 3], lambda lin: np.array([-2.0, 2.0]) * W_IE * _sin_lat(lin)
    ),
    "gravity gradient 2g/R on dr_d": _flip(5, 2, lambda lin: 2.0 * 9.81 / 6.371e6),
    "gravity latitude derivative on dr_n (dropped)": _drop_gravity_latitude,
    "transport rate in F_phiphi": _flip(7, 6),
    "earth rate in F_phir": _flip(6, 0),
    "specific force [f_n x]": _flip(slice(3, 6), slice(6, 9)),
    "accelerometer bias coupling C_nb": _flip(slice(3, 6), slice(9, 12)),
    "gyro bias coupling -C_nb": _flip(slice(6, 9), slice(12, 15)),
    "accelerometer scale factor C_nb diag(f_b)": _flip(slice(3, 6), slice(I_SA, I_SA + 3)),
    "gyro scale factor -C_nb diag(w_ib_b)": _flip(slice(6, 9), slice(I_SG, I_SG + 3)),
}


@pytest.mark.parametrize("name", list(MUTATIONS))
def test_each_coupling_is_checked(responses, name):
    """The same comparison with one term of F wrong: it must fail by a wide margin."""
    lins, fd = responses
    ci, cf = _config()
    n = N_STATES
    F = np.zeros((n, n))
    Phis = []
    for lin in lins:
        K.build_F(lin, ci, cf, F)
        Fm = F.copy()
        MUTATIONS[name](Fm, lin)
        A = Fm * lin[K.L_DT]
        Phis.append(np.eye(n) + A + A @ A / 2)  # the kernel's series, on the mutated F
    assert _misses(fd, Phis).max() > 5 * TOL, f"flipping {name} goes unnoticed"


def test_gravity_latitude_derivative_against_central_difference():
    for lat_deg in (-80.0, -33.0, 0.0, 12.0, 45.0, 55.75, 89.0):
        for h in (0.0, 3000.0, 12000.0):
            lat = math.radians(lat_deg)
            e = 1e-5
            ref = (normal_gravity_nb(lat + e, h) - normal_gravity_nb(lat - e, h)) / (2 * e)
            assert normal_gravity_dlat_nb(lat, h) == pytest.approx(ref, rel=1e-6, abs=1e-9)
