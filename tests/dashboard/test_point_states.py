"""What a trend point is drawn as: its own statistic against its own flight's tolerance, the
relation of the decision (affected_by never green, secondary_to in its state's colour), and
the prognosis leaving out flights another sensor explains."""

from __future__ import annotations

from navhealth.dashboard.figures import STATE_COLOURS
from navhealth.dashboard.point_states import (
    Relation,
    drawn_category,
    own_level,
    relation_of,
    worst,
)
from navhealth.dashboard.sensor_trends import Verdict, mark_sensor_points, sensor_prognosis
from navhealth.dashboard.trend_figures import AFFECTED_COLOUR, trend_figure


def test_own_level_against_tolerances():
    assert own_level(5.0, 9.8, 13.0) == "serviceable"
    assert own_level(9.8, 9.8, 13.0) == "serviceable"  # at the line: not beyond it
    assert own_level(10.0, 9.8, 13.0) == "degraded"
    assert own_level(13.0 * 80, 9.8, 13.0) == "failed"
    assert own_level(20.0, None, 13.0) == "failed"
    assert own_level(20.0, None, None) == "serviceable"  # no tolerance is never crossed
    assert own_level(None, 9.8, 13.0) is None
    assert own_level(float("nan"), 9.8, 13.0) is None


def test_drawn_category_never_hides_an_exceedance():
    aff = Relation("affected_by", "accel_x")
    sec = Relation("secondary_to", "accel_x")
    # relabelled serviceable because another sensor explains it: drawn as such, not green
    assert drawn_category("serviceable", "failed", aff) == "affected"
    assert drawn_category("serviceable", "serviceable", aff) == "affected"
    # failed in its own right, secondary to a primary: drawn in its own state
    assert drawn_category("failed", "failed", sec) == "failed"
    assert drawn_category("degraded", "failed", sec) == "failed"
    # the worse of the decision and the own statistic
    assert drawn_category("serviceable", "failed", None) == "failed"
    assert drawn_category("failed", "serviceable", None) == "failed"
    assert drawn_category("serviceable", "serviceable", None) == "serviceable"
    assert drawn_category(None, None, None) is None
    assert worst("degraded", None, "bogus", "serviceable") == "degraded"


def test_relation_of_reads_the_stored_forms():
    assert relation_of("accel_x", None) == Relation("affected_by", "accel_x")
    assert relation_of(None, "gyro_z") == Relation("secondary_to", "gyro_z")
    assert relation_of("accel_x", "gyro_z").kind == "affected_by"  # affected_by wins
    assert relation_of(None, None) is None
    assert relation_of("", "  ") is None
    # a JSON path on a JSON object or list gives its text (SQLite) or its value
    assert relation_of(None, '{"sensor": "accel_y", "kind": "step"}').other == "accel_y"
    assert relation_of(None, {"primary": "accel_y"}).other == "accel_y"
    assert relation_of(None, '["accel_x", "gyro_y"]').other == "accel_x, gyro_y"


def _pts(values, states, start=0):
    return [
        {
            "flight": f"fl_{i}",
            "flight_id": f"T-{i:04d}",
            "flight_hours": float(i),
            "value": v,
            "state": st,
        }
        for i, (v, st) in enumerate(zip(values, states, strict=True), start=start)
    ]


def test_mark_sensor_points_uses_each_flights_tolerance_and_shares_it_across_metrics():
    fs = _pts([2.0, 12.0, 1040.0, 12.0], ["serviceable", "serviceable", "serviceable", "failed"])
    beta = _pts([30.0, 40.0, 5000.0, 44.0], [p["state"] for p in fs])
    verdicts = {
        ("fl_2", "gyro_y"): Verdict("serviceable", Relation("affected_by", "accel_x")),
        ("fl_3", "gyro_y"): Verdict("failed", Relation("secondary_to", "accel_x")),
    }
    # flight 1 was judged against tighter tolerances than the ones drawn today
    tolerances = {("fl_1", "gyro_y"): {"degraded": 8.0, "failed": 11.0}}
    series = {"F_S_max": fs, "beta_S_max": beta}
    mark_sensor_points(
        series,
        sensor="gyro_y",
        verdicts=verdicts,
        tolerances=tolerances,
        limits=[("degraded", 10.0), ("failed", 13.0)],
    )
    assert [p["level"] for p in fs] == ["serviceable", "failed", "failed", "degraded"]
    assert [p["drawn"] for p in fs] == ["serviceable", "failed", "affected", "failed"]
    assert [p["drawn"] for p in beta] == [p["drawn"] for p in fs]  # the flight's verdict
    assert fs[2]["relation"] == Relation("affected_by", "accel_x")
    assert fs[3]["relation"].kind == "secondary_to"


def test_trend_figure_draws_an_affected_point_80x_over_the_line_not_green():
    pts = _pts([1.0, 1.2, 13.0 * 80, 1.1], ["serviceable"] * 4)
    pts[2]["drawn"] = "affected"
    pts[2]["note"] = "affected by accel_x · decision: serviceable"
    pts[3]["drawn"] = "failed"  # decision serviceable, own statistic failed
    fig = trend_figure(
        pts,
        title="gyro_y: F_S max",
        ytitle="F_S",
        limits=[("degraded", 9.8), ("failed", 13.0)],
        state_names={"serviceable": "serviceable", "affected": "explained by another sensor"},
    )
    traces = {tr["name"]: tr for tr in fig["data"][1:]}
    assert traces["serviceable"]["y"] == [1.0, 1.2]
    aff = traces["explained by another sensor"]
    assert aff["y"] == [13.0 * 80]
    assert aff["marker"]["color"] == AFFECTED_COLOUR != STATE_COLOURS["serviceable"]
    assert aff["marker"]["symbol"] != traces["serviceable"]["marker"]["symbol"]
    assert aff["text"] == ["T-0002: affected by accel_x · decision: serviceable"]
    assert traces["failed"]["y"] == [1.1]
    assert traces["failed"]["marker"]["color"] == STATE_COLOURS["failed"]


def test_flagged_points_survive_down_sampling_without_a_tolerance_line():
    # β_S max carries no tolerance line: a flagged flight in a flat stretch must still show
    values = [5.0 + 0.001 * i for i in range(1000)]
    pts = _pts(values, ["serviceable"] * 1000)
    pts[500]["drawn"] = "affected"
    fig = trend_figure(pts, title="t", ytitle="β_S", max_points=50)
    names = [tr["name"] for tr in fig["data"]]
    assert "affected" in names
    assert sum(len(tr["y"]) for tr in fig["data"][1:]) < 120


def test_prognosis_leaves_out_flights_explained_by_another_sensor():
    # a clean rising trend, plus one smeared flight far above it
    fs = _pts([1.0, 2.0, 3.0, 4.0, 5.0, 900.0], ["serviceable"] * 6)
    fs[5]["relation"] = Relation("affected_by", "accel_x")
    prog, n = sensor_prognosis(
        fs, breaks=[], limits=[("degraded", 9.8), ("failed", 13.0)], duration_h={}
    )
    assert n == 5
    assert prog.status == "to_limit" and prog.limit_name == "degraded"
    # slope 1 per hour from 5 at hour 4: 4.8 h to 9.8
    assert abs(prog.hours - 4.8) < 1e-9
    fs[5]["relation"] = None  # the same flight as the sensor's own: beyond the failed line
    prog, n = sensor_prognosis(fs, breaks=[], limits=[("failed", 13.0)], duration_h={})
    assert n == 6 and prog.status == "beyond"


def test_insufficient_data_is_not_drawn_serviceable():
    assert drawn_category("serviceable", None, None, insufficient=True) == "insufficient"
    assert drawn_category("serviceable", "serviceable", None, insufficient=True) == "insufficient"
    # a verdict worse than serviceable stays (a flag beside the state, not a state)
    assert drawn_category("failed", None, None, insufficient=True) == "failed"
    assert drawn_category("serviceable", None, Relation("affected_by", "x"), True) == "affected"
