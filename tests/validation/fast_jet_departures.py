"""The cycle on a 5-min fast jet with each departure from the filter's model, one at a time.

Prints, per seed and flight, the forward filter's diagonal NEES per state group (truth
interpolated to the epochs' own times), the GNSS channels' mean beta and the decision
(docs/simulation.md, "What the cycle says on such flights"). Usage::

    PYTHONPATH=backend .venv/bin/python tests/validation/fast_jet_departures.py 3 4
"""

from __future__ import annotations

import sys

import numpy as np

from navhealth.cycle import analyze_flight
from navhealth.estimation.consistency import true_state
from navhealth.flightlog.log import Truth
from navhealth.kinematics.rotations import dcm_to_euler
from navhealth.sensor_model import default_model
from navhealth.simulation import GnssCorrelated, profile_flight, simulate_flight
from navhealth.simulation.sampling import state_at

_ASYNC = {"gnss_phase_s": 0.013, "gnss_jitter_s": 0.001}
_LEVER = {"lever_arm_m": (4.0, 0.5, -1.2)}
_CORR = {"gnss_correlated": GnssCorrelated.from_position(1.0, 30.0)}
_MISMATCH = {"imu_mismatch": "moderate"}
CASES = {
    "aligned": {},
    "async": _ASYNC,
    "lever": _LEVER,
    "correlated": _CORR,
    "mismatch": _MISMATCH,
    "everything": {**_ASYNC, **_LEVER, **_CORR, **_MISMATCH},
}


def main(seeds: list[int]) -> None:
    for seed in seeds:
        tr = profile_flight("fast-jet", 300.0, airborne=True, seed=seed)
        for name, kw in CASES.items():
            log = simulate_flight(tr, seed=seed, with_truth=True, **kw)
            rep = analyze_flight(log, default_model())
            rec = rep.record
            st = state_at(tr, rec.t)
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
            ne = X[100:] ** 2 / rec.P_diag[100:, :15].astype(float)
            groups = [ne[:, a : a + 3].sum(axis=1).mean() for a in range(0, 15, 3)]
            beta = np.nanmean(rec.beta[:, :6], axis=0)
            s = rep.to_json()["summary"]
            print(
                f"seed {seed} {name:10s} NEES pos {groups[0]:7.2f} vel {groups[1]:6.2f} "
                f"att {groups[2]:6.2f} acc {groups[3]:6.2f} gyr {groups[4]:7.1f} | beta "
                f"{np.array2string(beta, precision=2)} | {s['state']} {s['failed']}"
            )


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [3, 4])
