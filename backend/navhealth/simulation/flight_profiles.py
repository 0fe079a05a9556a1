"""Flight profiles: the manoeuvring flight, a transport, a fast jet and a helicopter.

:func:`profile_flight` returns the :class:`~navhealth.simulation.trajectory.Trajectory` of a
named profile (:data:`PROFILES`):

* ``manoeuvring`` — :func:`~navhealth.simulation.trajectory.reference_flight`, the default of
  every study (unchanged);
* ``transport`` — cruise 230 m/s, standard-rate turns, step climbs and descents
  (:mod:`navhealth.simulation.fixed_wing`);
* ``fast-jet`` — cruise 190 m/s, sustained 1.4 g turns, reversals and aileron rolls
  (:mod:`navhealth.simulation.fixed_wing`);
* ``helicopter`` — hover with pedal turns, vertical climbs and descents, 40 m/s cruise,
  rotor vibration at 1/rev and 4/rev (:mod:`navhealth.simulation.helicopter`,
  :mod:`navhealth.simulation.profile_motion`).

Every profile is built the same way as the manoeuvring flight: C2 control profiles with
analytic derivatives, position by Gauss-Legendre quadrature of the velocity and the IMU
increments by Gauss-Legendre quadrature of ``f_b`` and ``omega_ib_b`` over each interval
(:mod:`navhealth.simulation.trajectory`). ``airborne=True`` (not for ``manoeuvring``) starts
in cruise at ``t = 0`` with no ground phases, for flights shorter than a ground-to-ground
one (down to 60 s).
"""

from __future__ import annotations

import numpy as np

from navhealth.simulation.fixed_wing import fixed_wing_plan
from navhealth.simulation.helicopter import helicopter_plan
from navhealth.simulation.maneuvering import MAX_DURATION_S, MIN_DURATION_S
from navhealth.simulation.profile_motion import _ProfileMotion, rotor_vibration
from navhealth.simulation.trajectory import Trajectory, _sample, reference_flight

__all__ = ["AIRBORNE_MIN_S", "PROFILES", "profile_flight"]

#: profile names accepted by :func:`profile_flight` (and ``navhealth simulate --profile``)
PROFILES = ("manoeuvring", "transport", "fast-jet", "helicopter")
#: shortest airborne flight [s]
AIRBORNE_MIN_S = 60.0
#: default start height of an airborne flight [m], per profile
_AIRBORNE_H = {"transport": 10000.0, "fast-jet": 5000.0, "helicopter": 300.0}


def profile_flight(
    profile: str = "manoeuvring",
    duration_s: float = 3600.0,
    *,
    imu_hz: float = 100.0,
    lat0_deg: float = 55.75,
    lon0_deg: float = 37.6,
    h0_m: float | None = None,
    heading0_deg: float = 30.0,
    seed: int = 0,
    airborne: bool = False,
    vibration: bool = True,
) -> Trajectory:
    """Reference trajectory of a named flight profile and its ideal IMU increments.

    Parameters
    ----------
    profile : str
        One of :data:`PROFILES`.
    duration_s : float
        Flight duration [s]: 600 to 36000 from the ground (the transport from 1040: its climb,
        acceleration to 230 m/s and descent need it; a shorter request says so), 60 to 36000
        airborne.
    imu_hz : float
        IMU rate [Hz], 10 to 2000; the helicopter's vibration (up to 21.7 Hz) needs at least
        50 Hz.
    lat0_deg, lon0_deg : float
        Start position [deg]; ``|lat0_deg| <= 75``.
    h0_m : float, optional
        Start ellipsoidal height [m]: default 180 from the ground; airborne 10000
        (transport), 5000 (fast jet) or 300 (helicopter).
    heading0_deg : float
        Initial heading [deg].
    seed : int
        Seed of the manoeuvre schedule (and of the vibration's frequencies and phases).
    airborne : bool
        Start in cruise (see module notes).
    vibration : bool
        Rotor vibration of the helicopter (ignored by the other profiles).

    Returns
    -------
    Trajectory
        As :func:`~navhealth.simulation.trajectory.reference_flight`.
    """
    if profile not in PROFILES:
        raise ValueError(f"unknown flight profile {profile!r}; known: {', '.join(PROFILES)}")
    if profile == "manoeuvring":
        if airborne:
            raise ValueError("the manoeuvring profile starts on the ground (airborne=False)")
        return reference_flight(
            duration_s,
            imu_hz=imu_hz,
            lat0_deg=lat0_deg,
            lon0_deg=lon0_deg,
            h0_m=180.0 if h0_m is None else h0_m,
            heading0_deg=heading0_deg,
            seed=seed,
        )
    lo = AIRBORNE_MIN_S if airborne else MIN_DURATION_S
    h0 = (_AIRBORNE_H[profile] if airborne else 180.0) if h0_m is None else float(h0_m)
    checks = [
        (
            lo <= duration_s <= MAX_DURATION_S,
            f"duration_s must be in [{lo:.0f}, {MAX_DURATION_S:.0f}] s; got {duration_s}",
        ),
        (10.0 <= imu_hz <= 2000.0, f"imu_hz must be in [10, 2000]; got {imu_hz}"),
        (
            not (profile == "helicopter" and vibration and imu_hz < 50.0),
            f"the helicopter's rotor vibration needs imu_hz >= 50 (got {imu_hz}); "
            "or vibration=False",
        ),
        (abs(lat0_deg) <= 75.0, f"|lat0_deg| must be <= 75; got {lat0_deg}"),
        (-500.0 <= h0 <= 15000.0, f"h0_m must be in [-500, 15000]; got {h0}"),
        (
            np.isfinite(lon0_deg) and np.isfinite(heading0_deg),
            "lon0_deg, heading0_deg must be finite",
        ),
    ]
    for ok, msg in checks:
        if not ok:
            raise ValueError(msg)
    duration_s, imu_hz = float(duration_s), float(imu_hz)
    heading0 = float(np.deg2rad(heading0_deg))
    if profile == "helicopter":
        plan, t_on, t_off = helicopter_plan(duration_s, heading0, int(seed), airborne)
        vib = None
        if vibration:
            rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7]))
            vib = rotor_vibration(rng, t_on, t_off)
        motion = _ProfileMotion(
            plan, duration_s, imu_hz, heading0, pitch_follows_path=False, vibration=vib
        )
    else:
        plan, roll = fixed_wing_plan(profile, duration_s, heading0, int(seed), airborne)
        motion = _ProfileMotion(plan, duration_s, imu_hz, heading0, roll=roll)
    start = (float(np.deg2rad(lat0_deg)), float(np.deg2rad(lon0_deg)), h0)
    return _sample(motion, duration_s, imu_hz, start, plan.segments)
