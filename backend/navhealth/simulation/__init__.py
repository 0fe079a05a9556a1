"""Flight simulation: reference trajectories, sensor errors, faults, flights and fleets.

Pure numpy/scipy. The public API:

* :func:`reference_flight`, :class:`Trajectory` — the true maneuvering flight and its ideal
  IMU increments (``trajectory``);
* :func:`gauss_markov`, :func:`white_increments` — exact error processes (``errors``);
* :class:`FaultSpec`, :func:`parse_fault`, :func:`resolve_magnitude` — fault injection
  (``faults``; ``SENSOR:KIND:START:MAG[:DURATION]``, DESIGN.md section 7);
* :func:`simulate_flight` — a FlightLog (format v1, in memory) with optional truth (``flight``),
  with GNSS timing and geometry that need not match the filter's: any GNSS/IMU rate ratio,
  ``gnss_phase_s``, ``gnss_jitter_s``, ``gnss_latency_s`` (declared or not) and ``lever_arm_m``
  (``gnss_timing``; the true state between IMU samples and the antenna in ``sampling``);
* :func:`profile_flight`, :data:`PROFILES` — the manoeuvring flight, a transport, a fast jet
  and a helicopter (``flight_profiles``);
* :class:`GnssCorrelated` — Gauss-Markov GNSS errors and multipath jumps (``gnss_errors``);
* :class:`ImuMismatch`, :data:`MISMATCH_LEVELS` — true IMU errors from another model than the
  filter's (``imu_mismatch``);
* :func:`simulate_fleet`, :class:`FleetPlan`, :class:`Ageing`, :func:`demo_fleet_plan` —
  N tails x M flights with ageing sensors and scheduled faults (``fleet``).

Every time is seconds since the log's ``start_utc``; the first IMU sample is ``t = 0``.
"""

from navhealth.simulation.errors import gauss_markov, white_increments
from navhealth.simulation.faults import (
    FAULT_KINDS,
    FAULT_SENSORS,
    FaultSpec,
    parse_fault,
    resolve_magnitude,
)
from navhealth.simulation.fleet import (
    Ageing,
    FleetFlight,
    FleetPlan,
    demo_fleet_plan,
    simulate_fleet,
)
from navhealth.simulation.flight import simulate_flight
from navhealth.simulation.flight_profiles import PROFILES, profile_flight
from navhealth.simulation.gnss_errors import (
    GnssCorrelated,
    parse_gnss_correlated,
    parse_gnss_multipath,
)
from navhealth.simulation.imu_mismatch import MISMATCH_LEVELS, ImuMismatch, parse_imu_mismatch
from navhealth.simulation.trajectory import Trajectory, reference_flight

__all__ = [
    "FAULT_KINDS",
    "FAULT_SENSORS",
    "Ageing",
    "FaultSpec",
    "GnssCorrelated",
    "ImuMismatch",
    "MISMATCH_LEVELS",
    "PROFILES",
    "FleetFlight",
    "FleetPlan",
    "Trajectory",
    "demo_fleet_plan",
    "gauss_markov",
    "parse_fault",
    "parse_gnss_correlated",
    "parse_gnss_multipath",
    "parse_imu_mismatch",
    "profile_flight",
    "reference_flight",
    "resolve_magnitude",
    "simulate_fleet",
    "simulate_flight",
    "white_increments",
]
