"""Fleet helper: naming, clock, ageing, scheduled faults, determinism, laziness."""

from __future__ import annotations

import types

import numpy as np
import pytest

from navhealth.sensor_model import default_model
from navhealth.simulation import (
    Ageing,
    FleetPlan,
    demo_fleet_plan,
    simulate_fleet,
    simulate_flight,
)


def test_names_serials_clock_and_laziness():
    fleet = simulate_fleet(2, 2, duration_s=600.0, seed=1)
    assert isinstance(fleet, types.GeneratorType)  # flights are produced one at a time
    got = list(fleet)
    assert [(f.tail, f.flight_index) for f in got] == [
        ("RA-89001", 0),
        ("RA-89001", 1),
        ("RA-89002", 0),
        ("RA-89002", 1),
    ]
    tail, j, log = got[3]  # unpacks as a 3-tuple
    m = log.manifest
    assert (tail, j, m.tail, m.flight_id) == ("RA-89002", 1, "RA-89002", "RA-89002-0002")
    assert (m.imu_serial, m.gnss_serial) == ("IMU-SIM-0002", "GNSS-SIM-0002")
    assert [f.log.manifest.start_utc for f in got] == [
        "2026-12-01T08:00:00Z",
        "2026-12-02T08:00:00Z",
        "2026-12-01T09:00:00Z",
        "2026-12-02T09:00:00Z",
    ]
    assert m.sensor_model is None and log.duration_s == 600.0
    # every flight has its own maneuvers and errors
    assert not np.array_equal(got[0].log.imu.dv, got[1].log.imu.dv)
    assert not np.array_equal(got[0].log.imu.dv, got[2].log.imu.dv)


def test_deterministic_by_seed_and_plumbed_into_simulate_flight():
    plan = FleetPlan(
        2, 3, duration_s=600.0, seed=7, ageing=Ageing(bias_sigma_growth=0.5, tau_drift=-0.2)
    )
    a = next(f for f in plan.flights() if f.flight_index == 2)
    b = next(f for f in plan.flights() if f.flight_index == 2)
    np.testing.assert_array_equal(a.log.imu.dtheta, b.log.imu.dtheta)
    ref = simulate_flight(
        duration_s=600.0,
        seed=plan.flight_seed(0, 2),
        true_model=plan.true_model(0, 2),
        tail="RA-89001",
        flight_id="RA-89001-0003",
    )
    np.testing.assert_array_equal(a.log.imu.dv, ref.imu.dv)
    np.testing.assert_array_equal(a.log.gnss.lat_deg, ref.gnss.lat_deg)
    other = FleetPlan(2, 3, duration_s=600.0, seed=8)
    assert other.flight_seed(0, 2) != plan.flight_seed(0, 2)


def test_ageing_grows_bias_sigma_and_drifts_tau():
    base = default_model()
    plan = FleetPlan(
        3,
        5,
        ageing={1: Ageing(bias_sigma_growth=0.1, tau_drift=0.5, sensors=("gyro_z",))},
    )
    m = plan.true_model(1, 4)
    assert m.gyro.z.bias_sigma == pytest.approx(base.gyro.z.bias_sigma * 1.1**4)
    assert m.gyro.z.tau_s == pytest.approx(base.gyro.z.tau_s * 1.5**4)
    assert m.gyro.x.tau_s == base.gyro.x.tau_s and m.accel.x == base.accel.x
    assert plan.true_model(1, 0) == base  # a new unit is the base model
    assert plan.true_model(0, 4) == base  # tails missing from the mapping do not age
    mild = FleetPlan(1, 3)  # default: +1 % bias sigma a flight
    assert mild.true_model(0, 2).accel.y.bias_sigma == pytest.approx(1e-3 * 1.01**2)


def test_scheduled_fault_hits_only_its_flight():
    faults = {(0, 1): ["accel_x:step:300:20sigma"]}
    plan = FleetPlan(1, 2, duration_s=600.0, seed=3, ageing=Ageing(), faults=faults)
    flights = list(plan.flights())
    for f in flights:
        j = f.flight_index
        clean = simulate_flight(duration_s=600.0, seed=plan.flight_seed(0, j))
        d = f.log.imu.dv - clean.imu.dv
        if j == 0:
            np.testing.assert_array_equal(d, 0.0)
        else:
            t = clean.imu.t
            np.testing.assert_array_equal(d[t <= 300.0], 0.0)
            np.testing.assert_allclose(d[t > 300.0, 0], 20e-3 * 0.01, rtol=1e-6)
            np.testing.assert_array_equal(d[:, 1:], 0.0)


def test_durations_drawn_in_range_whole_minutes():
    plan = FleetPlan(3, 4, duration_s=(900.0, 1800.0), seed=5)
    d = [plan.flight_duration(i, j) for i in range(3) for j in range(4)]
    assert all(900.0 <= x <= 1800.0 and x % 60 == 0 for x in d)
    assert len(set(d)) > 1
    assert d == [plan.flight_duration(i, j) for i in range(3) for j in range(4)]


def test_demo_plan():
    plan = demo_fleet_plan()
    assert (plan.n_tails, plan.n_flights) == (4, 6)
    assert all(900 <= plan.flight_duration(i, j) <= 1800 for i in range(4) for j in range(6))
    accel = [plan.faults.get((1, j), []) for j in range(6)]
    assert [len(a) for a in accel] == [0, 0, 0, 1, 1, 1]  # developing: later flights, growing
    assert any("gnss_pos:spikes" in str(s) for s in plan.faults[(2, 2)])
    taus = [plan.true_model(3, j).gyro.x.tau_s for j in range(6)]
    assert taus[0] == 300.0 and all(b > a for a, b in zip(taus, taus[1:], strict=False))
    assert plan.true_model(3, 5).accel.x.tau_s == 300.0


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"n_tails": 0, "n_flights": 1}, "n_tails"),
        ({"n_tails": 1, "n_flights": 1, "faults": {(1, 0): []}}, "outside"),
        ({"n_tails": 1, "n_flights": 1, "faults": {(0, 0): ["accel_x:boom:1:1"]}}, "unknown kind"),
        ({"n_tails": 1, "n_flights": 1, "duration_s": (100.0, 50.0)}, "duration_s"),
    ],
)
def test_plan_validation(kw, match):
    with pytest.raises(ValueError, match=match):
        FleetPlan(**kw)


def test_ageing_validation():
    with pytest.raises(ValueError, match="unknown sensors"):
        Ageing(sensors=("accel_w",))
    with pytest.raises(ValueError, match="> -1"):
        Ageing(tau_drift=-1.0)
