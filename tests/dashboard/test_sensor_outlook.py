"""The sensor's prognosis of the pages and the API (issue 17.4): F_S and bias fitted over the
same points, the nearer crossing shown with the statistic that drove it, "insufficient data"
with its reason; the page's sentence for each."""

from __future__ import annotations

import math

import pytest

from navhealth.dashboard.aircraft_queries import prognosis_text
from navhealth.dashboard.i18n import state_name, translator
from navhealth.dashboard.point_states import Relation
from navhealth.dashboard.sensor_outlook import (
    BIAS_LIMIT_NAME,
    BIAS_LIMIT_SIGMA,
    bias_limit,
    bias_trend_prognosis,
    outlook_json,
    sensor_outlook,
)
from navhealth.diagnostics.prognosis import bias_prognosis

LIMITS = [("degraded", 9.8), ("failed", 13.0)]
SIGMA = 1e-5  # a gyro's bias_sigma [rad/s]: the bias limit is 3e-5


def _pts(values, *, dur=1.0):
    """Points one flight of ``dur`` hours apart (``flight_hours`` before each flight)."""
    return [
        {"flight": f"f{i}", "flight_hours": i * dur, "value": v, "relation": None}
        for i, v in enumerate(values)
    ]


def _dur(n, dur=1.0):
    return {f"f{i}": dur for i in range(n)}


def _outlook(fs_values, bias_values, *, bias_sigma=SIGMA, breaks=()):
    n = max(len(fs_values), len(bias_values))
    return sensor_outlook(
        _pts(fs_values),
        _pts(bias_values),
        breaks=list(breaks),
        limits=LIMITS,
        bias_sigma=bias_sigma,
        duration_h=_dur(n),
    )


FLAT_FS = [3.0, 3.2, 2.9, 3.1, 3.0, 2.95]
FLAT_BIAS = [1e-6, -1e-6, 2e-6, 0.0, -2e-6, 1e-6]


def test_bias_trend_drives_when_it_crosses_first():
    # bias falling 4e-6 per flight hour from -0.5e-5: it meets -3e-5 long before F_S moves
    bias = [-0.5e-5 - 4e-6 * i + (1e-7 if i % 2 else -1e-7) for i in range(6)]
    o = _outlook(FLAT_FS, bias)
    assert o.fs.prognosis.status == "no_trend"
    assert o.bias.prognosis.status == "to_limit"
    assert o.chosen.statistic == "bias_mean" and o.chosen is o.bias
    p = o.chosen.prognosis
    assert p.limit == pytest.approx(-BIAS_LIMIT_SIGMA * SIGMA) and p.limit_name == BIAS_LIMIT_NAME
    assert p.slope < 0 and p.hours_lo <= p.hours <= p.hours_hi
    # the last point stands at 6 h, the line meets -3e-5 at about (3e-5 - 0.9e-5) / 4e-6 h later
    last_fit = -0.5e-5 - 4e-6 * 5
    assert p.hours == pytest.approx((-3e-5 - last_fit) / -4e-6, rel=0.05)


def test_fs_trend_drives_when_it_crosses_first():
    fs = [1.0, 2.0, 3.0, 4.0, 5.0]  # 1 per hour: 4.8 h from 5 (at 5 h) to 9.8
    bias = [0.0, 1e-6, 2e-6, 3e-6, 4e-6]  # 1e-6 per hour: 26 h from 4e-6 to 3e-5
    o = _outlook(fs, bias)
    assert o.fs.prognosis.status == o.bias.prognosis.status == "to_limit"
    assert o.chosen.statistic == "F_S_max"
    assert o.chosen.prognosis.hours == pytest.approx(4.8)
    assert o.bias.prognosis.hours == pytest.approx(26.0)


def test_beyond_comes_before_any_crossing_and_a_tie_goes_to_fs():
    o = _outlook([1.0, 2.0, 3.0, 4.0, 5.0], [0.0, 0.0, 0.0, 0.0, 3.5e-5])
    assert o.bias.prognosis.status == "beyond" and o.chosen.statistic == "bias_mean"
    o = _outlook([1.0, 2.0, 3.0, 4.0, 14.0], [0.0, 0.0, 0.0, 0.0, 3.5e-5])
    assert o.fs.prognosis.status == "beyond" and o.chosen.statistic == "F_S_max"
    o = _outlook(FLAT_FS, FLAT_BIAS)
    assert o.chosen.prognosis.status == "no_trend" and o.chosen.statistic == "F_S_max"


def test_insufficient_data_and_its_reasons():
    o = _outlook([1.0, 2.0, 3.0], [0.0, 1e-6, 2e-6])
    assert o.chosen.prognosis.status == "too_few" and o.chosen.reason == "few_points"
    assert o.chosen.prognosis.n == 3
    o = _outlook([], [])
    assert o.chosen.reason == "no_points" and o.bias.reason == "no_points"
    # every flight before the latest replacement: the current segment is empty
    o = _outlook([1.0, 2.0, 3.0, 4.0, 5.0], [0.0] * 5, breaks=[10.0])
    assert o.fs.reason == o.bias.reason == "no_points" and o.fs.points == 0
    # a model without a bias sigma gives no bias limit: insufficient, not "no trend"
    o = _outlook(FLAT_FS, FLAT_BIAS, bias_sigma=None)
    assert o.bias.prognosis.status == "too_few" and o.bias.reason == "no_limit"
    assert o.bias.prognosis.n == 6 and o.bias_limit is None
    assert o.chosen.statistic == "F_S_max"  # F_S had points enough: its "no trend" is shown
    # too few F_S points, a bias that does show its trend: the bias is shown
    bias = [0.0, 5e-6, 1e-5, 1.5e-5, 2e-5, 2.5e-5]
    o = _outlook([1.0, 2.0], bias)
    assert o.fs.reason == "few_points" and o.chosen.statistic == "bias_mean"
    assert bias_limit(0.0) is None and bias_limit(float("nan")) is None


def test_bias_points_follow_the_fs_rules():
    """Same segment and exclusions as F_S: replacements start over, affected_by left out."""
    bias = _pts([0.0, 1e-6, 2e-6, 3e-6, 4e-6, 9e-5])
    bias[5]["relation"] = Relation("affected_by", "accel_x")
    sp = bias_trend_prognosis(bias, breaks=[], limit=3e-5, duration_h=_dur(6))
    assert sp.points == 5 and sp.prognosis.status == "to_limit"
    assert sp.prognosis.hours == pytest.approx(26.0)  # from 4e-6 at 5 h, 1e-6 an hour
    # a secondary_to relation is the sensor's own fault: kept (and here beyond the limit)
    bias[5]["relation"] = Relation("secondary_to", "accel_x")
    sp = bias_trend_prognosis(bias, breaks=[], limit=3e-5, duration_h=_dur(6))
    assert sp.points == 6 and sp.prognosis.status == "beyond"
    sp = bias_trend_prognosis(bias, breaks=[2.0], limit=3e-5, duration_h=_dur(6))
    assert sp.points == 4


def test_service_function_is_bias_prognosis_on_the_segment():
    """The study and the service run one function: on plain points it is bias_prognosis at
    each flight's end hour."""
    vals = [2e-6, -1e-6, -5e-6, -8e-6, -1.3e-5, -1.5e-5, -2.1e-5]
    dur = 0.5
    pts = _pts(vals, dur=dur)
    sp = bias_trend_prognosis(pts, breaks=[], limit=3e-5, duration_h=_dur(7, dur))
    direct = bias_prognosis([(i + 1) * dur for i in range(7)], vals, 3e-5)
    assert sp.prognosis._replace(limit_name=None) == direct._replace(limit_name=None)


def test_json_has_the_shown_and_both_prognoses():
    bias = [0.0, 5e-6, 1e-5, 1.5e-5, 2e-5 + 1e-7, 2.5e-5 - 1e-7]
    js = outlook_json(_outlook(FLAT_FS, bias))
    assert js["statistic"] == "bias_mean" and js["status"] == "to_limit"
    assert js["F_S_max"]["status"] == "no_trend" and js["F_S_max"]["limit_name"] == "degraded"
    assert js["bias_mean"]["bias_limit"] == pytest.approx(3e-5)
    assert js["bias_mean"]["limit_sigma"] == BIAS_LIMIT_SIGMA
    assert js["hours"] == js["bias_mean"]["hours"] and js["limit_name"] == "bias"
    # an unbounded upper end is null, never Infinity (strict JSON)
    assert all(v is None or math.isfinite(v) for k, v in js.items() if k.startswith("hours"))


@pytest.mark.parametrize("lang", ["en", "ru"])
def test_page_sentences(lang):
    t = translator(lang)

    def state(s):
        return state_name(lang, s)

    bias = [0.0, 5e-6, 1e-5, 1.5e-5, 2e-5 + 1e-7, 2.5e-5 - 1e-7]
    o = _outlook(FLAT_FS, bias)
    text = prognosis_text(o.chosen.prognosis, t, state, reason=o.chosen.reason)
    assert t("bias_limit", k="3") in text and ("±3σ" in text)
    few = _outlook([1.0, 2.0, 3.0], [0.0, 0.0, 0.0])
    text = prognosis_text(few.chosen.prognosis, t, state, reason=few.chosen.reason)
    assert text == t("too_few_few_points", n=3, need=4)
    if lang == "en":
        assert text == "insufficient data: 3 of the 4 flights a trend needs"


def test_flights_too_short_to_judge_are_left_out_of_both_fits():
    """A flight whose result says ``insufficient_data`` carries no trend information: an
    outlier F_S or bias of a 1-minute log must not make (or break) a prognosis."""
    bias = [-0.5e-5 - 4e-6 * i for i in range(6)]
    fs, bs = _pts(FLAT_FS), _pts(bias)
    base = sensor_outlook(fs, bs, breaks=[], limits=LIMITS, bias_sigma=SIGMA, duration_h=_dur(6))
    fs[2]["value"], bs[2]["value"] = 40.0, 9e-5  # wild values of a too-short flight
    wild = sensor_outlook(fs, bs, breaks=[], limits=LIMITS, bias_sigma=SIGMA, duration_h=_dur(6))
    assert wild.fs.prognosis != base.fs.prognosis  # they would change the fits...
    fs[2]["insufficient"] = bs[2]["insufficient"] = True
    kept = sensor_outlook(fs, bs, breaks=[], limits=LIMITS, bias_sigma=SIGMA, duration_h=_dur(6))
    assert kept.fs.points == kept.bias.points == 5  # ...so they are left out
    assert kept.chosen.statistic == base.chosen.statistic == "bias_mean"
    assert kept.bias.prognosis.status == "to_limit"
    assert kept.bias.prognosis.hours == pytest.approx(base.bias.prognosis.hours, rel=0.3)
