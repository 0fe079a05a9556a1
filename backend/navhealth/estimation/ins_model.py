"""The INS/GNSS error-state model: states, dynamics, observations, and the closed loop.

Formulation
-----------
Phi-angle (navigation-frame attitude error) model in local-level NED, errors defined as
*computed minus true*. The base state (15) is

=========  =====  ===============================================================
index      name   meaning
=========  =====  ===============================================================
0-2        dr     position error, NED metres: [dlat (R_M+h), dlon (R_N+h) cos lat, -dh]
3-5        dv     NED velocity error [m/s]
6-8        phi    attitude error: C_nb(computed) = (I - [phi x]) C_nb(true) [rad]
9-11       ba     accelerometer error still uncorrected, body axes [m/s^2]
12-14      bg     gyro drift still uncorrected, body axes [rad/s]
=========  =====  ===============================================================

Optional augmented states for post-flight runs, in this order when enabled:
accelerometer scale factors ``sa`` (3), gyro scale factors ``sg`` (3), baro bias (1).

Dynamics (continuous, ``dx/dt = F x + G w``; :func:`_ins_kernels.build_F`)
---------------------------------------------------------------------------
* F-1 ``d(dr)/dt = F_rr dr + dv`` (transport-rate coupling in F_rr).
* F-2 ``d(dv)/dt = F_vr dr + F_vv dv + [f_n x] phi + C_nb ba (+ C_nb diag(f_b) sa)``;
  F_vv holds ``-[(2 w_ie + w_en) x]`` and F_vr the Coriolis/centripetal position terms
  and the vertical gravity gradient ``2 g / (sqrt(R_M R_N) + h)`` on ``dr_d``, plus the
  latitude derivative of normal gravity ``(dg/dlat) / (R_M + h)`` on ``dr_n`` in ``dv_d``.
* F-3 ``d(phi)/dt = F_pr dr + F_pv dv - [w_in x] phi - C_nb bg (- C_nb diag(w_ib_b) sg)``.
* F-4 ``d(ba)/dt = -ba / tau_a + w``, F-5 ``d(bg)/dt = -bg / tau_g + w``: first-order
  Gauss-Markov per axis with the model's sigma and tau (ALGORITHMS 6.1).
* F-6 scale factors: random constants with a small random walk (``q_sf``); baro bias:
  Gauss-Markov (sigma from the model, tau default 3600 s).
The F_rr, F_vr, F_vv, F_pr, F_pv blocks are those of the common NED phi-angle model
(e.g. Shin 2005, Groves 2013 ch. 14, the KF-GINS documentation).

Discretisation (:func:`_ins_kernels.build_transition`)
------------------------------------------------------
Per filter epoch (default 0.1 s), with F evaluated at the end-of-interval navigation state and
the interval-mean specific force: ``Phi = I + F dt + (F dt)^2 / 2`` and then the Gauss-Markov
diagonal entries replaced by their exact ``exp(-dt / tau)``. Noise: ``Q = G diag(q) G'`` with
``G`` taken at mid-interval, ``(I + F dt / 2) G0``, and ``q`` = PSD * dt for white noise
(velocity/angle random walk: noise density squared) and ``sigma^2 (1 - exp(-2 dt / tau))`` for
the Gauss-Markov drivers (exact). The series is second order in ``F dt``; for dt = 0.1 s the
largest entries of ``F dt`` are ~1e-3 (Schuler/earth-rate terms, ``|f| dt`` ~ 1 in the
velocity-attitude coupling is first order exact and its square term small), so the truncation
is far below the process noise. Van Loan was not used because it costs an (2n)^3 exponential
per epoch for no measurable gain at this step.

Observations (fixed processing order, ../shared/DESIGN.md section 3)
--------------------------------------------------------------------
Every measurement is processed at its own time of validity (the filter's epochs end there,
:mod:`.epochs`; a residual offset below 1 us, or 2 ms for a baro sample sharing a GNSS epoch,
is extrapolated with the INS velocity).
``gnss_pos_n, gnss_pos_e, gnss_pos_d``: ``z = r_ins + C_nb l - r_gnss`` (NED metres),
``h = [I, 0, [(C_nb l) x], 0 ...]``.
``gnss_vel_n, _e, _d``: ``z = v_ins + C_nb (w_nb x l) - v_gnss``,
``h = [0, I, [(C_nb (w_nb x l)) x], 0 ...]``, ``w_nb = w_ib - C_bn (w_ie + w_en)`` with
``w_ib`` the corrected rate of the IMU step that ends at the fix (the velocity a receiver
reports in the NED frame at its antenna; the attitude dependence of ``C_bn w_in``, at most
``|w_in| |l|`` = 1 mm/s per rad at 10 m, and the gyro bias in ``w_ib`` are left out of h).
``baro_alt`` (with the baro state): ``z = h_ins - (baro - b_hat)``, ``h`` = -1 on ``dr_d`` and
on the baro bias. Variances r from the log's sigma columns when present, else the model.

Closed loop
-----------
After each epoch's updates the estimate ``x_{i|i}`` is fed back: position, velocity and
attitude of the mechanization are corrected (``nav <- nav - x``, attitude by the rotation
``q(phi) * q``), the sensor-error estimates accumulate (``b_hat += x_b``) and correct every
following IMU increment (``dv_c = (dv - b_hat_a dt) / (1 + s_hat_a)``), and x is reset to 0.
Between updates the Gauss-Markov estimates decay with their own mean dynamics,
``b_hat <- exp(-dt / tau) b_hat``, so the prior of the error state stays exactly zero. The
record keeps ``x_{i|i}`` before the reset; the resets are known inputs, so the smoother runs
unchanged and the smoothed residual error of the corrected solution is ``-d_i``
(ALGORITHMS 3.1): smoothed position = corrected position - (-d_i), smoothed total sensor error
= ``b_hat_i - d_i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _ins_kernels as K

#: channel names in processing order
CHANNELS = (
    "gnss_pos_n",
    "gnss_pos_e",
    "gnss_pos_d",
    "gnss_vel_n",
    "gnss_vel_e",
    "gnss_vel_d",
    "baro_alt",
)
BASE_STATES = (
    "dr_n", "dr_e", "dr_d", "dv_n", "dv_e", "dv_d", "phi_n", "phi_e", "phi_d",
    "accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z",
)  # fmt: skip
#: index in x of the first sensor-error state: sensor s of SENSORS (accel_x ... gyro_z) is
#: state I_SENSORS + s in every layout
I_SENSORS = BASE_STATES.index("accel_x")


@dataclass(frozen=True)
class StateLayout:
    """Which states the filter carries and where they sit in x."""

    scale_factors: bool = False
    baro_bias: bool = False

    @property
    def n(self) -> int:
        """State dimension."""
        return 15 + (6 if self.scale_factors else 0) + (1 if self.baro_bias else 0)

    @property
    def i_sa(self) -> int:
        """Index of the first accelerometer scale-factor state, or -1."""
        return 15 if self.scale_factors else -1

    @property
    def i_sg(self) -> int:
        """Index of the first gyro scale-factor state, or -1."""
        return 18 if self.scale_factors else -1

    @property
    def i_baro(self) -> int:
        """Index of the baro-bias state, or -1."""
        return self.n - 1 if self.baro_bias else -1

    @property
    def names(self) -> tuple[str, ...]:
        """State names; sensor states use the contract's sensor names."""
        extra: list[str] = []
        if self.scale_factors:
            extra += [f"accel_sf_{a}" for a in "xyz"] + [f"gyro_sf_{a}" for a in "xyz"]
        if self.baro_bias:
            extra.append("baro_bias")
        return BASE_STATES + tuple(extra)

    @property
    def triads(self) -> dict[str, int]:
        """Start index of each 3-state sensor triad (for per-triad covariance blocks)."""
        out = {"accel": K.I_BA, "gyro": K.I_BG}
        if self.scale_factors:
            out["accel_sf"] = self.i_sa
            out["gyro_sf"] = self.i_sg
        return out

    def index(self, name: str) -> int:
        """Index of a state by name."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"no state {name!r} in this layout; states: {self.names}") from None


def transition_matrix(lin: np.ndarray, layout: StateLayout, cfg: tuple[np.ndarray, np.ndarray]):
    """Phi, G, q of one epoch from its linearisation vector (for tests and reports)."""
    ci, cf = cfg
    n = layout.n
    F = np.zeros((n, n))
    Phi = np.zeros((n, n))
    G = np.zeros((n, n - 3))
    q = np.zeros(n - 3)
    K.build_transition(np.ascontiguousarray(lin, float), ci, cf, F, Phi, G, q)
    return F, Phi, G, q
