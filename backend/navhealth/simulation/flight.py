"""A simulated flight: true trajectory + sensor error models + faults -> an in-memory FlightLog.

Notes
-----
Clock: every time is seconds since ``start_utc``; ``t[0] = 0`` is the first IMU sample, whose
increment covers ``(-dt, 0]`` with ``dt = 1 / imu_hz``.

IMU, per axis ``i`` (accelerometer in m/s^2, gyro in rad/s), increment ``k`` over
``(t[k-1], t[k]]``::

    y_k = u_k (1 + s_i) + (b_i + mu_i(t_k - dt/2)) dt + D_k + m_k n_i sqrt(dt) xi_k

``u_k`` is the ideal increment of the trajectory, ``s_i ~ N(0, scale_factor_sigma)`` the scale
factor (0 when the model has none), ``b_i ~ N(0, turn_on_bias_sigma)`` the turn-on bias (0 when
none), ``mu_i`` the Gauss-Markov bias (``bias_sigma``, ``tau_s``; exact AR(1), stationary start)
taken at mid-interval, ``D_k`` the exact interval integral of ``step``/``ramp`` faults,
``n_i`` the noise density and ``m_k`` the ``noise``-fault factor (1 when none). A ``scale``
fault then multiplies the whole ``y_k`` (and its white part) by ``1 + MAG`` on the increments
whose mid-interval time is in its window, and ``stuck`` faults freeze ``y``. The
mid-interval value stands for the interval mean of ``mu``: their difference has standard
deviation about ``sigma sqrt(dt / (6 tau))``, under 0.3 % of sigma for dt = 0.01 s and
tau >= 1 s.

Truth ``accel_err`` / ``gyro_err`` (rad/s, m/s^2) at IMU epoch ``k`` is the non-white part of
the error of increment ``k`` as a mean rate over its interval,
``(y_k - u_k - m_k n_i sqrt(dt) xi_k) / dt = s_i u_k / dt + b_i + mu_i + D_k / dt``: it includes
the scale-factor contribution ``s_i * (true rate)``; a ``scale`` fault makes it
``MAG * (true rate) + (1 + MAG) * (the other terms)``. On a ``stuck`` sample the error is
``(y_k - u_k) / dt`` whole (the frozen value carries the white noise of the sample it repeats).

With ``imu_mismatch`` the truth departs from that model: the Gauss-Markov bias takes
``sigma_factor * sigma`` and ``tau_factor * tau``, and a bias random walk, extra scale
factors, axis misalignment / non-orthogonality and optionally gyro g-sensitivity are added
(:mod:`navhealth.simulation.imu_mismatch`); the truth errors include them. With
``gnss_correlated`` Gauss-Markov position and velocity errors and multipath jumps are added to
the GNSS white noise below (:mod:`navhealth.simulation.gnss_errors`); the fixes' sigmas stay
the model's, as a receiver's do.

GNSS timing and geometry: fix ``j`` is valid at ``t_j = gnss_phase_s + j / gnss_hz + e_j``
with ``e_j ~ N(0, gnss_jitter_s)`` (independent per fix; the receiver knows its ``t_j``), and
is stamped ``t_j + gnss_latency_s`` (the manifest declares ``gnss.latency_s`` when
``gnss_latency_declared``, else the stamps are simply late). It measures the antenna at
``lever_arm_m`` (body FRD): ``r + C_nb l`` and ``v_n + C_nb (omega_nb_b x l)``
(:mod:`navhealth.simulation.sampling`, which also interpolates the true state between IMU
samples). With the defaults (no phase, jitter, latency or lever arm and ``imu_hz / gnss_hz``
an integer) the fixes fall on every ``imu_hz / gnss_hz``-th IMU epoch (``t = 0, 1/gnss_hz,
...``) and take the trajectory's samples exactly. Each fix is the true antenna position and
velocity plus white NED noise with the model's ``pos_sigma_m`` /
``vel_sigma_mps`` (metres turned into latitude/longitude with the local radii of curvature);
``sigma_pos`` / ``sigma_vel`` carry those sigmas. Random outliers (``gnss_outlier_rate``) add
``+-gnss_outlier_size_sigma`` sigma to every axis of position and velocity. Outages remove rows.
Baro altitude, at the GNSS times of validity and stamped there (outages do not touch it):
true ellipsoidal height of the IMU + a constant bias ``~ N(0, bias_sigma_m)`` + white noise
``noise_m``.

Headings (manifest ``initial`` and truth) are in [0, 360) degrees.

Random numbers come from independent streams keyed by ``(seed, unit, part)``, so adding a fault
or changing one unit's model leaves every other draw unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import TYPE_CHECKING, Any

import numpy as np

from navhealth.flightlog.log import FlightLog, ImuData, Initial, Manifest, Truth
from navhealth.kinematics.rotations import quat_to_euler
from navhealth.sensor_model import SENSORS, SensorModel, default_model
from navhealth.simulation.aiding import aiding
from navhealth.simulation.errors import gauss_markov, white_increments
from navhealth.simulation.faults import (
    FaultSpec,
    active_mask,
    hold_frozen,
    interval_integral,
    parse_fault,
    resolve_magnitude,
    stuck_mask,
)
from navhealth.simulation.gnss_errors import GnssCorrelated
from navhealth.simulation.gnss_timing import check_timing, fix_times
from navhealth.simulation.imu_mismatch import ImuMismatch, mismatch_increments, parse_imu_mismatch

if TYPE_CHECKING:
    from navhealth.simulation.trajectory import Trajectory

__all__ = ["simulate_flight"]

# random-stream keys: (seed, unit, part)
_UNIT_GNSS, _UNIT_BARO, _UNIT_FAULT = 10, 11, 100
_SF, _TURN_ON, _GM, _WHITE = 0, 1, 2, 3
_PART_JITTER = 3  # part of the GNSS unit's streams (0, 1, 2: position, velocity, outliers)


def _stream(seed: int, unit: int, part: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, unit, part]))


def simulate_flight(
    trajectory: Trajectory | None = None,
    *,
    duration_s: float = 3600.0,
    profile: str = "manoeuvring",
    airborne: bool = False,
    seed: int = 0,
    imu_hz: float = 100.0,
    gnss_hz: float = 10.0,
    true_model: SensorModel | None = None,
    faults: Sequence[FaultSpec | str] = (),
    ideal: bool = False,
    with_truth: bool = False,
    with_baro: bool = True,
    gnss_outages: Sequence[tuple[float, float]] = (),
    gnss_outlier_rate: float = 0.0,
    gnss_outlier_size_sigma: float = 10.0,
    gnss_phase_s: float = 0.0,
    gnss_jitter_s: float = 0.0,
    gnss_latency_s: float = 0.0,
    gnss_latency_declared: bool = True,
    lever_arm_m: Sequence[float] = (0.0, 0.0, 0.0),
    gnss_correlated: GnssCorrelated | None = None,
    imu_mismatch: ImuMismatch | str | None = None,
    tail: str = "SIM-0001",
    flight_id: str | None = None,
    start_utc: str = "2026-12-01T08:00:00Z",
    imu_serial: str = "IMU-SIM-0001",
    gnss_serial: str = "GNSS-SIM-0001",
    aircraft_type: str = "generic-jet",
) -> FlightLog:
    """Simulate one flight's IMU, GNSS and baro records (format v1, in memory).

    Parameters
    ----------
    trajectory : Trajectory, optional
        The true flight; by default ``profile_flight(profile, duration_s, imu_hz=imu_hz,
        seed=seed, airborne=airborne)`` (for the default profile ``reference_flight``, the 1 h
        maneuvering flight). Its sample rate must equal ``imu_hz``.
    duration_s : float
        Length of the default trajectory [s]; ignored when ``trajectory`` is given.
    profile : str
        Flight profile of the default trajectory: ``manoeuvring`` (default), ``transport``,
        ``fast-jet`` or ``helicopter`` (:mod:`navhealth.simulation.flight_profiles`).
    airborne : bool
        The default trajectory starts in cruise (not for ``manoeuvring``).
    seed : int
        Non-negative seed of every random draw (trajectory, errors, faults).
    imu_hz, gnss_hz : float
        IMU and GNSS rates [Hz], ``gnss_hz <= imu_hz``.
    true_model : SensorModel, optional
        The true error model (default preset ``mid-grade``). It is *not* written into the
        manifest: the analysis must not see the truth.
    faults : sequence of FaultSpec or str
        Injected faults (strings are parsed by :func:`parse_fault`); ``Nsigma`` magnitudes are
        resolved against ``true_model``.
    ideal : bool
        No model errors at all (bias, Gauss-Markov, scale factor, white noise, GNSS and baro
        noise and bias, outliers): the IMU increments are exactly the trajectory's. Explicit
        ``faults`` are still applied (``noise`` and ``tau`` then have nothing to act on).
    with_truth : bool
        Attach :class:`~navhealth.flightlog.log.Truth` (see module notes for the error terms).
    with_baro : bool
        Produce air data when the model has a ``baro`` block.
    gnss_outages : sequence of (float, float)
        Intervals ``[a, b)`` [s] without GNSS rows.
    gnss_outlier_rate : float
        Probability in [0, 1] that a GNSS epoch is an outlier.
    gnss_outlier_size_sigma : float
        Outlier size in multiples of the per-axis GNSS sigma.
    gnss_phase_s : float
        Time of validity of the first fix [s], in ``[0, 1 / gnss_hz)``: the GNSS grid's offset
        from the IMU grid.
    gnss_jitter_s : float
        Standard deviation of the white jitter of the fix times [s], at most
        ``0.1 / gnss_hz`` (the fixes stay in order).
    gnss_latency_s : float
        Receiver latency [s], in ``[0, 2]``: each fix is stamped this long after its time of
        validity.
    gnss_latency_declared : bool
        Write ``gnss.latency_s = gnss_latency_s`` into the manifest (the analysis then knows
        it); when False the stamps are late and the manifest says nothing.
    lever_arm_m : sequence of 3 float
        GNSS antenna position relative to the IMU in body FRD [m] (written into the manifest's
        ``gnss.lever_arm_m``), each within ±100 m.
    gnss_correlated : GnssCorrelated, optional
        Time-correlated GNSS errors (Gauss-Markov position/velocity, multipath jumps) added to
        the white noise; the fixes' sigmas stay the model's
        (:mod:`navhealth.simulation.gnss_errors`). None: white only, as before.
    imu_mismatch : ImuMismatch or str, optional
        True IMU errors from a different model than ``true_model`` (a level name such as
        ``"moderate"`` or ``"strong+g"``, :mod:`navhealth.simulation.imu_mismatch`). None or
        ``"none"``: exactly ``true_model``, as before.
    tail, flight_id, start_utc, imu_serial, gnss_serial, aircraft_type : str
        Manifest fields; ``flight_id`` defaults to ``f"{tail}-{seed:04d}"``.

    Returns
    -------
    FlightLog
        Manifest (initial state = true state at ``t[0]``, attitude included, no sensor model),
        IMU increments, GNSS fixes with sigmas, air data, and truth when requested.
    """
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    if not (np.isfinite(imu_hz) and imu_hz > 0):
        raise ValueError(f"imu_hz must be > 0, got {imu_hz!r}")
    if not (np.isfinite(gnss_hz) and 0 < gnss_hz <= imu_hz):
        raise ValueError(f"gnss_hz must be in (0, imu_hz={imu_hz:g}], got {gnss_hz!r}")
    timing = check_timing(gnss_hz, gnss_phase_s, gnss_jitter_s, gnss_latency_s, lever_arm_m)
    if not 0.0 <= gnss_outlier_rate <= 1.0:
        raise ValueError(f"gnss_outlier_rate must be in [0, 1], got {gnss_outlier_rate!r}")
    outages = _check_outages(gnss_outages)
    try:
        datetime.fromisoformat(start_utc)
    except (TypeError, ValueError):
        raise ValueError(f"start_utc {start_utc!r} is not an ISO-8601 time") from None
    model = default_model() if true_model is None else true_model
    specs = [parse_fault(f) if isinstance(f, str) else f for f in faults]
    for f in specs:
        if not isinstance(f, FaultSpec):
            raise ValueError(f"faults must be FaultSpec or str, got {type(f).__name__}")

    if trajectory is None:
        from navhealth.simulation.flight_profiles import profile_flight

        trajectory = profile_flight(
            profile, duration_s, imu_hz=imu_hz, seed=seed, airborne=airborne
        )
    t = np.asarray(trajectory.t, float)
    n = t.size
    if n < 2:
        raise ValueError(f"trajectory needs at least 2 samples, got {n}")
    dt = 1.0 / imu_hz
    if abs(t[0]) > 1e-9 or np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        raise ValueError(
            f"trajectory must start at t=0 and be uniform at imu_hz={imu_hz:g} Hz "
            f"(got t[0]={t[0]:g}, spacing {t[1] - t[0]:g} s)"
        )

    by_sensor: dict[str, list[FaultSpec]] = {}
    for f in specs:
        by_sensor.setdefault(f.sensor, []).append(f)

    if isinstance(imu_mismatch, str):
        imu_mismatch = parse_imu_mismatch(imu_mismatch)
    if imu_mismatch is not None and imu_mismatch == parse_imu_mismatch("none"):
        imu_mismatch = None
    dv, dth, acc_err, gyr_err = _imu(trajectory, t, dt, model, by_sensor, seed, ideal, imu_mismatch)
    gnss, baro = aiding(
        trajectory,
        fix_times(t, imu_hz, gnss_hz, timing, _stream(seed, _UNIT_GNSS, _PART_JITTER)),
        timing,
        model,
        by_sensor,
        specs,
        seed,
        ideal,
        outages,
        gnss_outlier_rate,
        gnss_outlier_size_sigma,
        with_baro,
        gnss_correlated,
    )
    euler0 = np.degrees(quat_to_euler(np.asarray(trajectory.q_nb[0], float)))
    v0 = np.asarray(trajectory.v_n[0], float)
    initial = Initial(
        lat_deg=float(np.degrees(trajectory.lat[0])) + 0.0,
        lon_deg=float(np.degrees(trajectory.lon[0])) + 0.0,
        alt_m=float(trajectory.h[0]) + 0.0,
        vn=float(v0[0]) + 0.0,
        ve=float(v0[1]) + 0.0,
        vd=float(v0[2]) + 0.0,
        roll_deg=float(euler0[0]) + 0.0,
        pitch_deg=float(euler0[1]) + 0.0,
        heading_deg=float(euler0[2] % 360.0) + 0.0,
    )
    manifest = Manifest(
        tail=tail,
        flight_id=flight_id if flight_id is not None else f"{tail}-{seed:04d}",
        start_utc=start_utc,
        imu_kind="increments",
        imu_rate_hz=float(imu_hz),
        initial=initial,
        imu_serial=imu_serial,
        gnss_serial=gnss_serial,
        gnss_rate_hz=float(gnss_hz),
        lever_arm_m=timing.lever,
        gnss_latency_s=timing.latency if gnss_latency_declared else 0.0,
        aircraft_type=aircraft_type,
    )
    truth = None
    if with_truth:
        euler = np.degrees(quat_to_euler(np.asarray(trajectory.q_nb, float)))
        euler[:, 2] %= 360.0
        truth = Truth(
            t=t.copy(),
            lat_deg=np.degrees(np.asarray(trajectory.lat, float)),
            lon_deg=np.degrees(np.asarray(trajectory.lon, float)),
            alt_m=np.asarray(trajectory.h, float).copy(),
            v_n=np.asarray(trajectory.v_n, float).copy(),
            euler_deg=euler,
            accel_err=acc_err,
            gyro_err=gyr_err,
        )
    return FlightLog(
        manifest=manifest,
        imu=ImuData(t=t.copy(), dv=dv, dtheta=dth),
        gnss=gnss,
        air=baro,
        truth=truth,
    )


def _check_outages(outages: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    out = []
    for item in outages:
        try:
            a, b = (float(x) for x in item)
        except (TypeError, ValueError):
            raise ValueError(f"a GNSS outage must be (start_s, end_s), got {item!r}") from None
        if not (np.isfinite(a) and np.isfinite(b) and b > a):
            raise ValueError(f"GNSS outage {item!r} needs finite start < end")
        out.append((a, b))
    return out


def _imu(
    traj: Any,
    t: np.ndarray,
    dt: float,
    model: SensorModel,
    by_sensor: dict[str, list[FaultSpec]],
    seed: int,
    ideal: bool,
    mismatch: ImuMismatch | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Measured increments and the true non-white error rates, per axis."""
    n = t.size
    t_lo, t_mid = t - dt, t - 0.5 * dt
    ideal_inc = np.hstack([np.asarray(traj.dv, float), np.asarray(traj.dtheta, float)])
    if ideal_inc.shape != (n, 6):
        raise ValueError(f"trajectory dv/dtheta must be ({n}, 3) each, got {ideal_inc.shape}")
    meas = np.empty((n, 6))
    err = np.empty((n, 6))
    gm_sigma, gm_tau = 1.0, 1.0  # truth / model factors (the mismatch's)
    extra = None
    if mismatch is not None and not ideal:
        gm_sigma, gm_tau = mismatch.sigma_factor, mismatch.tau_factor
        sig = np.array([model.axis(name).bias_sigma for name in SENSORS])
        extra = mismatch_increments(ideal_inc, dt, sig, mismatch, seed)
    for i, name in enumerate(SENSORS):
        ax = model.axis(name)
        u = ideal_inc[:, i]
        y = u.copy()  # y = u (1 + s) + (b + mu) dt + D + m n sqrt(dt) xi
        white = np.zeros(n)
        mult = np.ones(n)
        tau_events: list[tuple[int, float]] = []
        faults = by_sensor.get(name, [])
        for f in faults:
            mag = float(resolve_magnitude(f, model)[0])
            if f.kind in ("step", "ramp"):
                y += interval_integral(f, mag, t_lo, t)  # D_k, exact over (t[k-1], t[k]]
            elif f.kind == "noise":
                mult[active_mask(f, t_mid)] *= mag  # m_k
            elif f.kind == "tau":
                k0 = int(np.searchsorted(t_mid, f.start_s, "left"))
                tau_events.append((k0, mag))
                if np.isfinite(f.end_s):
                    k1 = int(np.searchsorted(t_mid, f.end_s, "left"))
                    tau_events.append((k1, float(ax.tau_s) * gm_tau))
        if not ideal:
            s = ax.scale_factor_sigma or 0.0
            sf = s * _stream(seed, i, _SF).standard_normal() if s > 0 else 0.0
            b0s = ax.turn_on_bias_sigma or 0.0
            b0 = b0s * _stream(seed, i, _TURN_ON).standard_normal() if b0s > 0 else 0.0
            tau_events.sort(key=lambda e: e[0])
            mu = gauss_markov(
                n,
                dt,
                ax.bias_sigma * gm_sigma,
                ax.tau_s * gm_tau,
                _stream(seed, i, _GM),
                tau_from=tau_events,
            )
            white = white_increments(n, dt, ax.noise_density, _stream(seed, i, _WHITE)) * mult
            y += sf * u + (b0 + mu) * dt + white
            if extra is not None:
                y += extra[:, i]
        for f in faults:
            if f.kind == "scale":  # the whole output, its errors included, times 1 + MAG
                on = active_mask(f, t_mid)
                factor = 1.0 + float(resolve_magnitude(f, model)[0])
                y[on] *= factor
                white[on] *= factor
        for f in faults:
            if f.kind == "stuck":
                frozen = stuck_mask(f, t_mid)
                y = hold_frozen(y, frozen)
                white[frozen] = 0.0  # the frozen value's noise is part of its error
        meas[:, i] = y
        err[:, i] = (y - u - white) / dt
    return meas[:, :3], meas[:, 3:], err[:, :3], err[:, 3:]
