"""Forward pass of the unified cycle: closed-loop INS/GNSS U-D filter and its record.

The record
----------
Everything the smoother and the diagnosis need, per filter epoch i (E epochs) and per scalar
channel j (7, in the order of :data:`ins_model.CHANNELS`): the linearisation ``lin`` from which
``Phi_i`` is rebuilt, ``x_{i|i}`` before the reset, the corrected navigation solution, the
running sensor-error estimates, ``diag P_{i|i}``, and per update ``nu, r_nom, r_eff, w, s_a,
alpha_nom, beta, used``.

Memory choice: **checkpoint-and-recompute.** The U-D factors are stored only at every
``checkpoint``-th epoch (the prior); the smoother recomputes each segment's factors and gains
forward from its checkpoint with the same kernels (bit-identical, since the covariance
recursion does not depend on the data), then sweeps it backward. This costs one more
covariance pass and saves ``n^2`` floats per epoch, which is what makes a 10 h flight at
10 Hz with 21 states fit in 1 GB. What is only reported (variances, weights, beta, the
pre-reset estimate) is kept in float32; the prior inflations, rare, as a list (``sa_at``,
``sa_val``); the prior variances for the sensor-error states only; and the GNSS fixes are
converted per fix by the kernel, not copied whole-flight (issue 13: their freed copies were
left as 43 MB of heap holes under the record). ``ForwardRecord.nbytes`` reports the actual
size: 27.4 MB per flight-hour at 15 states, 31.2 MB at 21 (10-min flight, seed 0, scaled).
The 10 h / 10 Hz GNSS / 21-state forward and smoothing pass peaks at 0.954 GB (VmHWM of the
whole process, including 0.23 GB of interpreter and imports and the 0.24 GB input log; was
1.019 GB before issue 13), measured by ``tests/benchmarks/bench_estimation.py --measure`` on
its 10 h log (``make bench``'s memory table) with the numba cache warm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navhealth.flightlog.log import FlightLog
from navhealth.kinematics.rotations import dcm_to_quat, euler_to_quat
from navhealth.sensor_model import SensorModel

from . import _ins_kernels as K
from ._ud_kernels import MODE_CHERNODAROV, MODE_HUBER, MODE_NONE, MODE_REJECT
from .epochs import epoch_grid
from .ins_model import CHANNELS, StateLayout

FloatArray = NDArray[np.float64]

#: gamma^2 = 1 + 3 sqrt(2): the instantaneous tolerance of beta (ALGORITHMS 4)
GAMMA2 = 1.0 + 3.0 * math.sqrt(2.0)

#: the mechanization integrates increments; below this rate a maneuvering flight's motion is
#: not resolved (PX4's reduced-rate sensor_combined at 8.6 Hz made the INS diverge at once)
MIN_IMU_HZ = 20.0

_ROBUST_MODES = {
    "none": MODE_NONE,
    "huber": MODE_HUBER,
    "chernodarov": MODE_CHERNODAROV,
    "reject": MODE_REJECT,
}


@dataclass(frozen=True)
class FilterOptions:
    """Settings of the forward filter (stored with every result so it can be reproduced).

    Parameters
    ----------
    filter_dt : float
        Filter epoch interval [s], rounded to a whole number of IMU samples.
    robust : {"huber", "chernodarov", "reject", "none"}
        Influence function applied as R inflation (Form A, ALGORITHMS 5.2).
    huber_c : float
        Huber limit c (default sqrt(gamma^2) = 2.29); the rejection limit for "reject".
    adaptive : bool
        Prior inflation (ALGORITHMS 5.3) while a channel's window F exceeds eta^2_N.
    window : int
        Window N of the adaptive trigger.
    adaptive_trigger : float, optional
        Sliding-window F above which prior inflation is allowed (see ``eta2``).
    scale_factors : bool
        Augment accelerometer and gyro scale-factor states (21 states).
    baro : bool or None
        Use baro altitude with a baro-bias state; None means "when the log has air data".
    checkpoint : int
        Epochs between stored covariance checkpoints (the smoother recomputes each segment
        from its checkpoint, exactly whatever the interval; 200 keeps a 10 h, 21-state
        flight's checkpoints at 6 MB instead of 25 MB at 50, with the smoother's segment
        buffers under 1 MB).
    gnss_sigma_floor : bool
        Use the sensor model's GNSS sigmas as a floor under the log's per-fix sigmas (real
        receivers report RTK-level sigmas that ignore lever-arm, timing and multipath errors).
    keep_covariance : bool
        Also keep the full posterior U-D factors of every epoch (``U_post``, ``d_post``);
        for consistency checks on short flights (n^2 floats per epoch).
    """

    filter_dt: float = 0.1
    robust: str = "huber"
    huber_c: float = math.sqrt(GAMMA2)
    adaptive: bool = True
    window: int = 30
    adaptive_trigger: float | None = None
    scale_factors: bool = False
    baro: bool | None = False
    checkpoint: int = 200
    sigma_pos0_m: float = 3.0
    sigma_vel0_mps: float = 0.1
    sigma_att0_rad: tuple[float, float, float] = (1e-3, 1e-3, 5e-3)
    scale_factor_sigma: float = 1e-4
    q_scale_factor: float = 1e-14
    baro_tau_s: float = 3600.0
    r_min: float = 1e-8
    keep_covariance: bool = False
    gnss_sigma_floor: bool = False

    def __post_init__(self) -> None:
        if self.robust not in _ROBUST_MODES:
            raise ValueError(f"robust must be one of {sorted(_ROBUST_MODES)}, got {self.robust!r}")
        if not self.filter_dt > 0 or self.window < 1 or self.checkpoint < 1:
            raise ValueError("filter_dt > 0, window >= 1 and checkpoint >= 1 are required")

    @property
    def eta2(self) -> float:
        """Window mean of beta above which prior inflation is allowed (default 25).

        Inflating the whole prior (ALGORITHMS 5.3) lets the filter absorb a misfit into every
        state, which smears a sensor fault into the coupled states and hides it from the
        smoother's statistics: measured on 20-min flights with a 20-sigma accelerometer step,
        the paper's eta^2_N trigger moved the blame to gyro z in 2 of 3 seeds. So the trigger
        is set at divergence level (innovations persistently about 5 sigma, beta of the
        velocity channels in the tens to thousands), where keeping the filter tracking matters
        more; a 200-sigma step then stays tracked (filtered position RMS 0.17 m instead of 2.4 m
        on a 20-min flight).
        """
        return 25.0 if self.adaptive_trigger is None else self.adaptive_trigger


@dataclass
class ForwardRecord:
    """What the forward pass produced, per epoch (axis 0) and per channel (axis 1 of 7)."""

    t: FloatArray  #: (E,) epoch times [s since start_utc], at the measurements (epochs.py)
    k: NDArray[np.int64]  #: (E,) IMU sample whose interval (t[k-1], t[k]] holds the epoch
    lin: FloatArray  #: (E, 24) linearisation of the step into epoch i
    x: NDArray[np.float32]  #: (E, n) x_{i|i} before the reset
    nav: FloatArray  #: (E, 10) corrected navigation state [lat, lon, h, v_n, q_nb]
    est: NDArray[np.float32]  #: (E, n - 9) running sensor-error estimates after feedback
    P_diag: NDArray[np.float32]  #: (E, n) diag P_{i|i}
    #: (E, n - 9) diag P_{i|i-1} of the sensor-error states (columns as ``est``)
    P_prior_sensor_diag: NDArray[np.float32]
    lever_n: FloatArray  #: (E, 6) [C_nb l, C_nb (omega_nb_b x l)] at the measurement
    nu: FloatArray  #: (E, 7) innovations (NaN where no update)
    r_nom: NDArray[np.float32]  #: (E, 7) nominal variances
    r_eff: FloatArray  #: (E, 7) variances actually applied (r / w)
    weight: NDArray[np.float32]  #: (E, 7) robust weights
    #: (S,) flat index i * 7 + j (ascending) of each update whose prior was inflated
    sa_at: NDArray[np.int64]
    sa_val: FloatArray  #: (S,) its inflation factor s_a != 1 (dense view: ``s_a``)
    alpha: NDArray[np.float32]  #: (E, 7) nominal innovation variances h P h' + r_nom
    beta: NDArray[np.float32]  #: (E, 7) nu^2 / alpha (nominal r, ALGORITHMS 1.3)
    used: NDArray[np.int8]  #: (E, 7) 1 where the channel updated the state
    t_meas: FloatArray  #: (E, 2) time of the GNSS fix and the baro sample used (NaN: none)
    ckpt_U: FloatArray  #: (C, n, n) prior U at checkpoint epochs
    ckpt_d: FloatArray  #: (C, n)
    U_post: FloatArray  #: (E, n, n) posterior U when options.keep_covariance, else (0, n, n)
    d_post: FloatArray  #: (E, n) or (0, n)
    layout: StateLayout
    ci: NDArray[np.int64]
    cf: FloatArray
    options: FilterOptions
    model: SensorModel
    channels: tuple[str, ...] = field(default=CHANNELS)

    @property
    def nbytes(self) -> int:
        """Size of the record's arrays in bytes."""
        return sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray))

    @property
    def s_a(self) -> FloatArray:
        """(E, 7) prior inflation factors, 1 where none (built from sa_at / sa_val on each access).

        The record keeps only the inflated updates: the filter inflates on a persistent misfit
        only (``FilterOptions.eta2``), so on most flights there are none, and a dense float64
        array would be 20 MB of ones per 10 h flight.
        """
        out = np.ones((self.n_epochs, len(self.channels)))
        out.reshape(-1)[self.sa_at] = self.sa_val
        return out

    @property
    def n_epochs(self) -> int:
        """Number of filter epochs E."""
        return int(self.t.shape[0])

    def channel(self, name: str) -> int:
        """Column of a channel in the per-channel arrays."""
        return self.channels.index(name)


def _config(model: SensorModel, layout: StateLayout, options: FilterOptions, use_baro: bool):
    ci = np.zeros(K.CI_SIZE, dtype=np.int64)
    ci[K.CI_N] = layout.n
    ci[K.CI_SA] = layout.i_sa
    ci[K.CI_SG] = layout.i_sg
    ci[K.CI_BARO] = layout.i_baro
    ci[K.CI_ROBUST] = _ROBUST_MODES[options.robust]
    ci[K.CI_ADAPTIVE] = 1 if options.adaptive else 0
    ci[K.CI_WINDOW] = options.window
    ci[K.CI_CKPT] = options.checkpoint
    ci[K.CI_USE_BARO] = 1 if use_baro else 0
    ci[K.CI_GNSS_FLOOR] = 1 if options.gnss_sigma_floor else 0
    cf = np.zeros(K.CF_SIZE)
    for a, ax in enumerate("xyz"):
        acc = getattr(model.accel, ax)
        gyr = getattr(model.gyro, ax)
        cf[K.CF_TAU_A + a] = acc.tau_s
        cf[K.CF_TAU_G + a] = gyr.tau_s
        cf[K.CF_SIG_A + a] = acc.bias_sigma
        cf[K.CF_SIG_G + a] = gyr.bias_sigma
        cf[K.CF_ND_A + a] = acc.noise_density
        cf[K.CF_ND_G + a] = gyr.noise_density
    baro = model.baro
    cf[K.CF_TAU_BARO] = baro.tau_s if baro and baro.tau_s else options.baro_tau_s
    cf[K.CF_SIG_BARO] = baro.bias_sigma_m if baro else 10.0
    cf[K.CF_C] = options.huber_c
    cf[K.CF_THR] = GAMMA2
    cf[K.CF_ETA2] = options.eta2
    cf[K.CF_Q_SF] = options.q_scale_factor
    cf[K.CF_R_MIN] = options.r_min
    cf[K.CF_R_GNSS : K.CF_R_GNSS + 3] = np.square(model.gnss.pos_sigma_m)
    cf[K.CF_R_GNSS + 3 : K.CF_R_GNSS + 6] = np.square(model.gnss.vel_sigma_mps)
    return ci, cf


def initial_attitude(log: FlightLog, seconds: float = 2.0) -> FloatArray:
    """q_nb at t[0]: from the manifest, else by coarse alignment on the stationary start.

    Coarse alignment: levelling from the mean specific force (roll, pitch) and gyrocompassing
    from the mean angular rate (heading), over the first ``seconds`` of IMU data; the reader
    has already checked that such a log begins stationary.
    """
    ini = log.manifest.initial
    if ini.roll_deg is not None and ini.pitch_deg is not None and ini.heading_deg is not None:
        return euler_to_quat(
            math.radians(ini.roll_deg), math.radians(ini.pitch_deg), math.radians(ini.heading_deg)
        )
    t = log.imu.t
    sel = t <= t[0] + seconds
    dt = float(np.sum(np.diff(t[sel]))) or 1.0
    f_b = log.imu.dv[sel][1:].sum(axis=0) / dt
    w_b = log.imu.dtheta[sel][1:].sum(axis=0) / dt
    # rows of C_nb: down = -f/|f|, north from the horizontal part of the earth rate
    down_b = -f_b / np.linalg.norm(f_b)
    north_b = w_b - np.dot(w_b, down_b) * down_b
    nn = np.linalg.norm(north_b)
    if nn < 1e-9:
        raise ValueError("coarse alignment failed: no measurable earth rate in the first samples")
    north_b /= nn
    east_b = np.cross(down_b, north_b)
    C_nb = np.vstack([north_b, east_b, down_b])
    return dcm_to_quat(C_nb)


def run_forward(
    log: FlightLog, model: SensorModel, options: FilterOptions | None = None
) -> ForwardRecord:
    """Run the closed-loop forward filter over one flight (steps 1-2 of the unified cycle).

    Parameters
    ----------
    log : FlightLog
        A validated flight log (increments in body FRD, GNSS in WGS-84).
    model : SensorModel
        The sensor model the filter assumes.
    options : FilterOptions, optional
        Filter settings; defaults when omitted.

    Returns
    -------
    ForwardRecord
        The record the smoother and the diagnosis consume.
    """
    options = options or FilterOptions()
    imu, gnss = log.imu, log.gnss
    if len(imu.t) < 3:
        raise ValueError("the flight has fewer than 3 IMU samples")
    if len(gnss.t) == 0:
        raise ValueError("the flight has no GNSS fixes: nothing to aid the INS with")
    dt_imu = float(np.median(np.diff(imu.t)))
    if dt_imu > 1.0 / MIN_IMU_HZ:
        raise ValueError(
            f"the IMU is recorded at {1.0 / dt_imu:.3g} Hz, too sparse for strapdown "
            f"integration (at least {MIN_IMU_HZ:g} Hz is needed; a logger's reduced-rate "
            "profile keeps averages of a few milliseconds, not the motion in between)"
        )
    has_air = log.air is not None and len(log.air.t) > 0
    use_baro = has_air if options.baro is None else (bool(options.baro) and has_air)
    layout = StateLayout(scale_factors=options.scale_factors, baro_bias=use_baro)
    ci, cf = _config(model, layout, options, use_baro)
    n = layout.n

    ini = log.manifest.initial
    nav0 = np.zeros(10)
    nav0[0] = math.radians(ini.lat_deg)
    nav0[1] = math.radians(ini.lon_deg)
    nav0[2] = ini.alt_m
    nav0[3:6] = [ini.vn, ini.ve, ini.vd]
    nav0[6:10] = initial_attitude(log)

    sig0 = np.zeros(n)
    sig0[0:3] = options.sigma_pos0_m
    sig0[3:6] = options.sigma_vel0_mps
    sig0[6:9] = options.sigma_att0_rad
    for a, ax in enumerate("xyz"):
        acc = getattr(model.accel, ax)
        gyr = getattr(model.gyro, ax)
        sig0[9 + a] = math.hypot(acc.bias_sigma, acc.turn_on_bias_sigma or 0.0)
        sig0[12 + a] = math.hypot(gyr.bias_sigma, gyr.turn_on_bias_sigma or 0.0)
        if layout.scale_factors:
            sig0[15 + a] = acc.scale_factor_sigma or options.scale_factor_sigma
            sig0[18 + a] = gyr.scale_factor_sigma or options.scale_factor_sigma
    if layout.baro_bias:
        sig0[layout.i_baro] = cf[K.CF_SIG_BARO]
    U0 = np.eye(n)
    d0 = sig0**2

    # GNSS: the kernel converts each fix to radians and variances (from the log's sigmas, or
    # the model's in cf; _model_kernels.gnss_fix) instead of whole-flight copies made here
    f64 = np.ascontiguousarray
    if gnss.sigma_pos is not None and gnss.sigma_vel is not None:
        sig_pos, sig_vel = f64(gnss.sigma_pos, float), f64(gnss.sigma_vel, float)
    else:
        sig_pos = sig_vel = np.zeros((0, 3))
    if has_air:
        assert log.air is not None
        air_t, air_alt = log.air.t, log.air.baro_alt_m
    else:
        air_t, air_alt = np.zeros(0), np.zeros(0)
    air_r = (model.baro.noise_m if model.baro else 1.0) ** 2

    # times of validity: the receiver stamps its fixes gnss.latency_s late
    g_t = np.asarray(gnss.t, float) - log.manifest.gnss_latency_s
    grid = epoch_grid(imu.t, options.filter_dt, g_t, air_t if use_baro else None)
    k_ep = grid.k
    E = len(k_ep)
    m = len(CHANNELS)
    C = (E + options.checkpoint - 1) // options.checkpoint

    def zeros(*shape: int) -> FloatArray:
        return np.zeros(shape)

    def zeros32(*shape: int) -> NDArray[np.float32]:
        return np.zeros(shape, dtype=np.float32)

    # Exact replay by the smoother needs lin, nu, r_eff, used, lever_n, the checkpoints
    # (float64) and the inflations (the kernel returns them as a list); what is only reported
    # or tested (x, variances, weights, beta, the running sensor-error estimates, which the
    # kernel carries in float64) is float32.
    rec: dict[str, Any] = dict(
        lin=zeros(E, K.LIN_SIZE), x=zeros32(E, n), nav=zeros(E, 10), est=zeros32(E, n - 9),
        P_diag=zeros32(E, n), P_prior_sensor_diag=zeros32(E, n - 9), lever_n=zeros(E, 6),
        nu=zeros(E, m),
        r_nom=zeros32(E, m), r_eff=zeros(E, m), weight=zeros32(E, m),
        alpha=zeros32(E, m), beta=zeros32(E, m), used=np.zeros((E, m), dtype=np.int8),
        t_meas=zeros(E, 2), ckpt_U=zeros(C, n, n), ckpt_d=zeros(C, n),
    )  # fmt: skip
    E_full = E if options.keep_covariance else 0
    rec["U_post"], rec["d_post"] = zeros(E_full, n, n), zeros(E_full, n)
    lever_b = np.asarray(log.manifest.lever_arm_m, dtype=float)
    rec["sa_at"], rec["sa_val"] = K.ins_forward(
        f64(imu.t, float), f64(imu.dv, float), f64(imu.dtheta, float), nav0, k_ep, grid.t,
        grid.gnss_ep, f64(g_t), f64(gnss.lat_deg, float), f64(gnss.lon_deg, float),
        f64(gnss.alt_m, float), f64(gnss.v_n, float), sig_pos, sig_vel,
        grid.air_ep if use_baro else np.zeros(0, np.int64), f64(air_t, float),
        f64(air_alt, float), float(air_r), lever_b,
        ci, cf, U0, d0,
        rec["lin"], rec["x"], rec["nav"], rec["est"], rec["P_diag"],
        rec["P_prior_sensor_diag"], rec["lever_n"], rec["nu"], rec["r_nom"], rec["r_eff"],
        rec["weight"], rec["alpha"],
        rec["beta"], rec["used"], rec["t_meas"], rec["ckpt_U"], rec["ckpt_d"],
        rec["U_post"], rec["d_post"],
    )  # fmt: skip
    if not np.all(np.isfinite(rec["nav"])):
        raise ValueError("the forward filter diverged (non-finite navigation state)")
    return ForwardRecord(
        t=grid.t, k=k_ep, layout=layout, ci=ci, cf=cf,
        options=options, model=model, **rec,
    )  # fmt: skip
