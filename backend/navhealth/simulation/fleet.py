"""A simulated fleet: N tails x M flights with per-tail sensor ageing and scheduled faults.

Notes
-----
Tail ``i`` (0-based) is ``f"{tail_prefix}{tail_base + i}"`` (``RA-89001``, ``RA-89002``, …), with
IMU serial ``IMU-SIM-{i+1:04d}`` and GNSS serial ``GNSS-SIM-{i+1:04d}``. Flight ``j`` (0-based)
of tail ``i`` is ``f"{tail}-{j+1:04d}"``, starts ``j`` days after ``start_utc`` (plus ``i``
hours, so tails do not share start times), and has its own seed derived from
``(seed, i, j)``, hence its own maneuvers and error realisation.

Ageing: on flight ``j`` the true model of a tail's aged sensors has
``bias_sigma * (1 + bias_sigma_growth) ** j`` and ``tau_s * (1 + tau_drift) ** j`` (the
rates are per flight and may be negative for tau). Flights are generated lazily: the
fleet is an iterator, since one hour at 100 Hz is about 20 MB of arrays.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from typing import NamedTuple

import numpy as np

from navhealth.flightlog.log import FlightLog
from navhealth.sensor_model import SENSORS, SensorModel, default_model
from navhealth.simulation.faults import FaultSpec, parse_fault
from navhealth.simulation.flight import simulate_flight

__all__ = ["Ageing", "FleetFlight", "FleetPlan", "demo_fleet_plan", "simulate_fleet"]


@dataclass(frozen=True)
class Ageing:
    """Per-flight drift of a tail's true sensor model.

    Attributes
    ----------
    bias_sigma_growth : float
        Relative growth of ``bias_sigma`` per flight (0.02 = +2 % a flight), > -1.
    tau_drift : float
        Relative change of ``tau_s`` per flight, > -1.
    sensors : tuple of str
        Axes that age (default all six).
    """

    bias_sigma_growth: float = 0.0
    tau_drift: float = 0.0
    sensors: tuple[str, ...] = SENSORS

    def __post_init__(self) -> None:
        if not (self.bias_sigma_growth > -1 and self.tau_drift > -1):
            raise ValueError(f"ageing rates must be > -1 per flight, got {self}")
        unknown = set(self.sensors) - set(SENSORS)
        if unknown:
            raise ValueError(f"ageing: unknown sensors {sorted(unknown)}; expected {SENSORS}")

    def apply(self, model: SensorModel, flight_index: int) -> SensorModel:
        """The model after ``flight_index`` flights of ageing (a new object)."""
        data = copy.deepcopy(model.to_dict())
        for name in self.sensors:
            kind, ax = name.split("_")
            axis = data[kind][ax]
            axis["bias_sigma"] *= (1.0 + self.bias_sigma_growth) ** flight_index
            axis["tau_s"] *= (1.0 + self.tau_drift) ** flight_index
        return SensorModel.model_validate(data)


NO_AGEING = Ageing()
#: default fleet ageing: bias sigma +1 % a flight on every axis
MILD_AGEING = Ageing(bias_sigma_growth=0.01)


class FleetFlight(NamedTuple):
    """One simulated flight of the fleet; unpacks as ``(tail, flight_index, log)``."""

    tail: str
    flight_index: int  #: 0-based index of the flight within its tail
    log: FlightLog


@dataclass(frozen=True)
class FleetPlan:
    """What :func:`simulate_fleet` generates; ``plan.flights()`` runs it.

    Attributes
    ----------
    n_tails, n_flights : int
        Fleet size and flights per tail.
    duration_s : float or (float, float)
        Flight length [s], or a range from which each flight's length is drawn (whole minutes).
    seed : int
        Master seed.
    ageing : Ageing or mapping tail index -> Ageing
        Sensor ageing (tails missing from a mapping do not age).
    faults : mapping (tail index, flight index) -> sequence of FaultSpec or str
        Scheduled faults.
    base_model : SensorModel, optional
        True model of a new unit (default ``mid-grade``); ``tail_models`` overrides per tail.
    """

    n_tails: int
    n_flights: int
    duration_s: float | tuple[float, float] = 1800.0
    seed: int = 0
    ageing: Ageing | Mapping[int, Ageing] = MILD_AGEING
    faults: Mapping[tuple[int, int], Sequence[FaultSpec | str]] = field(default_factory=dict)
    base_model: SensorModel | None = None
    tail_models: Mapping[int, SensorModel] = field(default_factory=dict)
    imu_hz: float = 100.0
    gnss_hz: float = 10.0
    tail_prefix: str = "RA-"
    tail_base: int = 89001
    start_utc: str = "2026-12-01T08:00:00Z"
    with_truth: bool = False

    def __post_init__(self) -> None:
        if int(self.n_tails) != self.n_tails or self.n_tails < 1:
            raise ValueError(f"n_tails must be a positive integer, got {self.n_tails!r}")
        if int(self.n_flights) != self.n_flights or self.n_flights < 1:
            raise ValueError(f"n_flights must be a positive integer, got {self.n_flights!r}")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        lo, hi = self._duration_range()
        if not (0 < lo <= hi):
            raise ValueError(
                f"duration_s must be > 0 (or a range lo <= hi), got {self.duration_s!r}"
            )
        for key, specs in self.faults.items():
            i, j = key
            if not (0 <= i < self.n_tails and 0 <= j < self.n_flights):
                raise ValueError(
                    f"fault schedule key {key!r} outside "
                    f"{self.n_tails} tails x {self.n_flights} flights"
                )
            for s in specs:
                if isinstance(s, str):
                    parse_fault(s)  # fail early, naming the bad part
        try:
            datetime.fromisoformat(self.start_utc)
        except ValueError:
            raise ValueError(f"start_utc {self.start_utc!r} is not an ISO-8601 time") from None

    def _duration_range(self) -> tuple[float, float]:
        d = self.duration_s
        if isinstance(d, tuple | list):
            return float(d[0]), float(d[1])
        return float(d), float(d)

    def tail(self, i: int) -> str:
        """Tail number of tail index ``i``."""
        return f"{self.tail_prefix}{self.tail_base + i}"

    def flight_seed(self, i: int, j: int) -> int:
        """Seed of flight ``j`` of tail ``i`` (derived from the master seed)."""
        return int(np.random.SeedSequence([self.seed, i, j]).generate_state(1)[0])

    def flight_duration(self, i: int, j: int) -> float:
        """Length of flight ``j`` of tail ``i`` [s]."""
        lo, hi = self._duration_range()
        if lo == hi:
            return lo
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, i, j, 1]))
        return float(max(lo, min(hi, 60.0 * round(rng.uniform(lo, hi) / 60.0))))

    def ageing_of(self, i: int) -> Ageing:
        """Ageing of tail ``i``."""
        if isinstance(self.ageing, Ageing):
            return self.ageing
        return self.ageing.get(i, NO_AGEING)

    def true_model(self, i: int, j: int) -> SensorModel:
        """The true sensor model of tail ``i`` on flight ``j`` (after ageing)."""
        base = self.tail_models.get(i, self.base_model or default_model())
        return self.ageing_of(i).apply(base, j)

    def flights(self) -> Iterator[FleetFlight]:
        """Generate the fleet, tail by tail, flight by flight."""
        start = datetime.fromisoformat(self.start_utc)
        for i in range(int(self.n_tails)):
            tail = self.tail(i)
            for j in range(int(self.n_flights)):
                t0 = start + timedelta(days=j, hours=i)
                log = simulate_flight(
                    duration_s=self.flight_duration(i, j),
                    seed=self.flight_seed(i, j),
                    imu_hz=self.imu_hz,
                    gnss_hz=self.gnss_hz,
                    true_model=self.true_model(i, j),
                    faults=list(self.faults.get((i, j), ())),
                    with_truth=self.with_truth,
                    tail=tail,
                    flight_id=f"{tail}-{j + 1:04d}",
                    start_utc=t0.strftime("%Y-%m-%dT%H:%M:%SZ"),
                    imu_serial=f"IMU-SIM-{i + 1:04d}",
                    gnss_serial=f"GNSS-SIM-{i + 1:04d}",
                )
                yield FleetFlight(tail, j, log)


def simulate_fleet(
    n_tails: int,
    n_flights: int,
    *,
    duration_s: float | tuple[float, float] = 1800.0,
    seed: int = 0,
    ageing: Ageing | Mapping[int, Ageing] = MILD_AGEING,
    faults: Mapping[tuple[int, int], Sequence[FaultSpec | str]] | None = None,
    base_model: SensorModel | None = None,
    tail_models: Mapping[int, SensorModel] | None = None,
    imu_hz: float = 100.0,
    gnss_hz: float = 10.0,
    with_truth: bool = False,
) -> Iterator[FleetFlight]:
    """Simulate ``n_tails`` x ``n_flights`` flights lazily (see :class:`FleetPlan`).

    Yields
    ------
    FleetFlight
        ``(tail, flight_index, log)`` in tail-major order; deterministic by ``seed``.
    """
    plan = FleetPlan(
        n_tails=n_tails,
        n_flights=n_flights,
        duration_s=duration_s,
        seed=seed,
        ageing=ageing,
        faults=dict(faults or {}),
        base_model=base_model,
        tail_models=dict(tail_models or {}),
        imu_hz=imu_hz,
        gnss_hz=gnss_hz,
        with_truth=with_truth,
    )
    return plan.flights()


def demo_fleet_plan(seed: int = 2026) -> FleetPlan:
    """The demo's small fleet: 4 tails x 6 flights of 15-30 min.

    * ``RA-89001``: healthy, mild ageing (bias sigma +1 % a flight).
    * ``RA-89002``: a developing ``accel_x`` fault: a 10, 20 and 40 sigma step at 300 s on
      flights 4, 5 and 6.
    * ``RA-89003``: a GNSS glitch episode on flight 3: 60 m position spikes for 10 s at 400 s.
    * ``RA-89004``: gyro correlation time drifting by +40 % a flight (300 s to about 1600 s).
    """
    faults: dict[tuple[int, int], list[FaultSpec | str]] = {
        (1, 3): ["accel_x:step:300:10sigma"],
        (1, 4): ["accel_x:step:300:20sigma"],
        (1, 5): ["accel_x:step:300:40sigma"],
        (2, 2): ["gnss_pos:spikes:400:60:10"],
    }
    ageing = {
        0: MILD_AGEING,
        1: MILD_AGEING,
        2: MILD_AGEING,
        3: Ageing(tau_drift=0.4, sensors=("gyro_x", "gyro_y", "gyro_z")),
    }
    return FleetPlan(
        n_tails=4, n_flights=6, duration_s=(900.0, 1800.0), seed=seed, ageing=ageing, faults=faults
    )
