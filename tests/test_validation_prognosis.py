"""The prognosis study's bookkeeping (tests/validation/studies/prognosis.py) on hand-made flights.

The study itself simulates hundreds of flights (``make validate``); here its scoring of one
unit is checked on per-flight estimates placed exactly on the ageing line, where the
prognosis must land on the closed-form crossing hour.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "validation"))

from studies import prognosis as study  # noqa: E402

FLIGHT_H = 0.5


def _unit(sign: float = 1.0) -> dict:
    sigma = 1e-3
    limit = 3 * sigma
    b0 = 0.5 * sigma * sign
    h_star = 6.0
    return {"unit": 0, "sensor": "accel_z", "sigma": sigma, "limit": limit, "b0": b0,
            "rate_per_h": (sign * limit - b0) / h_star, "h_star": h_star, "flights": 8,
            "flight_s": FLIGHT_H * 3600, "seed0": 0}  # fmt: skip


def _flights(unit: dict, at: float, affected: int | None = None) -> list[dict]:
    """Eight flights whose estimate is the ageing line at ``at`` of the flight (0 start, 1 end)."""
    out = []
    for j in range(8):
        h0 = j * FLIGHT_H
        b = unit["b0"] + unit["rate_per_h"] * (h0 + at * FLIGHT_H)
        out.append({"unit": 0, "j": j, "seed": j, "hours_start": h0, "hours": FLIGHT_H,
                    "bias_mean": b, "true_mean": b + 1e-6 * (j % 3),
                    "state": "serviceable", "affected_by": "gyro_y" if j == affected else None,
                    "F_S_max": 1.0 + 0.1 * j, "F_S_tol": {"F_S_degraded": 8.0,
                                                          "F_S_failed": 12.0},
                    "insufficient": False})  # fmt: skip
    return out


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_points_on_the_line_give_the_known_crossing(sign):
    unit = _unit(sign)
    s = study._score(unit, _flights(unit, at=1.0))
    assert s["status"] == "to_limit" and s["n"] == 8
    assert s["last"] == pytest.approx(4.0)
    assert s["true_left"] == pytest.approx(2.0)
    assert s["hours"] == pytest.approx(2.0, abs=1e-9)
    assert s["err"] == pytest.approx(0.0, abs=1e-9)
    assert s["covered"]


def test_mid_flight_estimates_at_end_hours_predict_half_a_flight_late():
    """A flight's mean bias is its middle's; placed at its end it predicts T/2 late."""
    unit = _unit()
    s = study._score(unit, _flights(unit, at=0.5))
    assert s["err"] == pytest.approx(FLIGHT_H / 2, abs=1e-9)


def test_flights_explained_by_another_sensor_are_left_out():
    unit = _unit()
    s = study._score(unit, _flights(unit, at=1.0, affected=3))
    assert s["n"] == 7 and s["left_out"] == 1
    assert s["err"] == pytest.approx(0.0, abs=1e-9)
    assert s["fs_status"] in ("to_limit", "no_trend")  # the service's F_S prognosis ran


def test_plan_is_at_least_twenty_units_and_quick_is_a_prefix():
    full, quick = study._plan_units(False), study._plan_units(True)
    assert len(full) >= 20
    assert {u["sensor"] for u in full} == set(study.SENSORS)
    assert (
        quick[0]["h_star"] == full[0]["h_star"] and quick[0]["rate_per_h"] == full[0]["rate_per_h"]
    )
    for u in full:  # the closed form: the ageing line meets the limit at h*
        assert abs(u["b0"] + u["rate_per_h"] * u["h_star"]) == pytest.approx(u["limit"])


@pytest.mark.parametrize("affected", [None, 3])
def test_study_scores_the_service_prognosis(affected):
    """One path: the study's answer is the service's bias prognosis of the same points (and,
    under it, bias_prognosis at the flights' end hours, what the study called before)."""
    from navhealth.dashboard.point_states import Relation
    from navhealth.dashboard.sensor_outlook import bias_trend_prognosis
    from navhealth.diagnostics.prognosis import bias_prognosis

    unit = _unit(-1.0)
    fl = _flights(unit, at=0.5, affected=affected)
    for j, f in enumerate(fl):  # scatter about the line, so the interval has a width
        f["bias_mean"] += (1, -1, 0.5, -0.5)[j % 4] * 0.1 * unit["sigma"]
    s = study._score(unit, fl)
    pts = [{"flight": str(f["j"]), "flight_hours": f["hours_start"], "value": f["bias_mean"],
            "relation": Relation("affected_by", f["affected_by"]) if f["affected_by"] else None}
           for f in fl]  # fmt: skip
    svc = bias_trend_prognosis(
        pts, breaks=[], limit=unit["limit"], duration_h={str(f["j"]): f["hours"] for f in fl}
    ).prognosis
    used = [f for f in fl if not f["affected_by"]]
    direct = bias_prognosis(
        [f["hours_start"] + f["hours"] for f in used], [f["bias_mean"] for f in used], unit["limit"]
    )
    assert s["status"] == svc.status == direct.status == "to_limit"
    assert (s["hours"], s["lo"], s["hi"]) == (svc.hours, svc.hours_lo, svc.hours_hi)
    assert svc._replace(limit_name=None) == direct._replace(limit_name=None)
    assert s["lo"] < s["hours"] < s["hi"]
