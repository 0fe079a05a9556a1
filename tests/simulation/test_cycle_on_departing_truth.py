"""The whole cycle on a flight the filter did not design: a 5-min fast jet with everything on.

Asynchronous 10 Hz GNSS (phase 13 ms, jitter 1 ms), a 4 m lever arm, Gauss-Markov GNSS
position errors (1 m, 30 s; velocity 1/30 m/s, 30 s) on top of the white noise and the
``moderate`` IMU mismatch. The test asks only that the cycle runs and returns a complete
report; what the cycle says about such a flight is measured, not asserted (the filter's
model is wrong here by construction): see the report of the branch that added it and
docs/simulation.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from navhealth.cycle import analyze_flight
from navhealth.estimation.consistency import true_state
from navhealth.flightlog.log import Truth
from navhealth.kinematics.rotations import dcm_to_euler
from navhealth.sensor_model import default_model
from navhealth.simulation import GnssCorrelated, profile_flight, simulate_flight
from navhealth.simulation.sampling import state_at

SEED = 3
EVERYTHING = dict(
    gnss_hz=10.0,
    gnss_phase_s=0.013,
    gnss_jitter_s=0.001,
    lever_arm_m=(4.0, 0.5, -1.2),
    gnss_correlated=GnssCorrelated.from_position(1.0, 30.0),
    imu_mismatch="moderate",
)


def _nav_nees(log, rep, tr) -> float:
    """Mean over epochs (after 10 s) of the 9 navigation states' diagonal NEES."""
    rec = rep.record
    st = state_at(tr, rec.t)  # truth at the epochs' own times (they are off the IMU grid)
    truth = Truth(
        t=rec.t,
        lat_deg=np.degrees(st.lat),
        lon_deg=np.degrees(st.lon),
        alt_m=st.h,
        v_n=st.v_n,
        euler_deg=np.degrees(dcm_to_euler(st.C_nb)),
        accel_err=log.truth.accel_err[rec.k],
        gyro_err=log.truth.gyro_err[rec.k],
    )
    X = true_state(rec.nav, rec.est, truth, np.arange(rec.t.size))
    return float(np.mean(np.sum(X[100:, :9] ** 2 / rec.P_diag[100:, :9], axis=1)))


@pytest.mark.slow
def test_fast_jet_with_everything_on_returns_a_report() -> None:
    tr = profile_flight("fast-jet", 300.0, airborne=True, seed=SEED)
    assert tr.phase_intervals("roll") and tr.phase_intervals("turn")
    model = default_model()
    log = simulate_flight(tr, seed=SEED, with_truth=True, **EVERYTHING)
    rep = analyze_flight(log, model)
    js = rep.to_json()
    assert js["summary"]["state"] in ("serviceable", "degraded", "failed")
    assert set(js["sensors"]) >= {"accel_x", "gyro_z", "gnss"}
    assert np.all(np.isfinite(rep.record.nav)) and np.all(np.isfinite(rep.smoothed.d))
    assert np.isfinite(_nav_nees(log, rep, tr))  # the truth comparison is computable
