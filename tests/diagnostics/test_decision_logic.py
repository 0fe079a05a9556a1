"""Decision logic of the diagnosis on synthetic statistics (independent of the filter)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2, gumbel_r

from navhealth.diagnostics.calibration import thresholds_from_maxima
from navhealth.diagnostics.channels import BETA_GROSS, GAMMA2, eta2, window_means
from navhealth.diagnostics.decision import (
    ChannelState,
    UnitDecision,
    advisories,
    aiding_decisions,
    channel_state,
    refine_onsets,
    sensor_decisions,
)
from navhealth.diagnostics.sensors import (
    EnvelopeTest,
    onset_time,
    sensor_series,
    windowed_mean,
)


def test_tolerance_constants():
    assert GAMMA2 == pytest.approx(5.2426, abs=1e-4)
    assert chi2.sf(GAMMA2, 1) == pytest.approx(0.0220, abs=1e-4)
    assert BETA_GROSS == pytest.approx(28.37, abs=0.01)
    # ALGORITHMS 4 table: eta^2 = 1 + 3 sqrt(2/N) and the exact quantile column
    assert eta2(30) == pytest.approx(1.775, abs=1e-3)
    assert eta2(30, "quantile") == pytest.approx(1.954, abs=1e-3)
    assert chi2.sf(30 * eta2(30), 30) == pytest.approx(5.6e-3, rel=0.05)


def test_window_means_against_a_loop():
    rng = np.random.default_rng(1)
    b = rng.chisquare(1, 1000)
    b[[5, 77, 400]] = np.nan
    fin = b[np.isfinite(b)]
    expect = [fin[i * 30 : (i + 1) * 30].mean() for i in range(len(fin) // 30)]
    np.testing.assert_allclose(window_means(b, 30), expect)


def test_windowed_mean_against_a_loop():
    rng = np.random.default_rng(2)
    t = np.arange(0, 600, 0.1)
    x = rng.chisquare(1, len(t))
    x[1000:1500] = np.nan  # a stretch that is not testable
    grid, F = windowed_mean(t, x, window_s=120.0, step_s=5.0)
    for g, f in zip(grid, F, strict=True):
        sel = (t > g - 120.0) & (t <= g)
        ok = np.isfinite(x[sel])
        if ok.sum() < 0.5 * sel.sum():
            assert np.isnan(f)
        else:
            assert f == pytest.approx(x[sel][ok].mean(), rel=1e-12)


def test_channel_state_false_alarm_rate_matches_the_binomial_law():
    """On white chi2(1) innovations a 1 h channel is almost never degraded or failed."""
    rng = np.random.default_rng(3)
    t = np.arange(36000) * 0.1
    states = [
        channel_state(rng.chisquare(1, 36000), t, n_glitches=0, hours=1.0)[0] for _ in range(40)
    ]
    # expected 2.1e-4 degraded per channel-hour: 40 hours with any is a < 1 % event
    assert states.count("serviceable") == 40


def test_channel_state_detects_a_variance_step_and_dates_it():
    rng = np.random.default_rng(4)
    t = np.arange(12000) * 0.1
    beta = rng.chisquare(1, 12000)
    beta[5000:] *= 6.0
    state, first, onset, evidence = channel_state(beta, t, n_glitches=0, hours=1 / 3)
    assert state == "failed"
    assert 497.0 <= onset <= 503.0
    # the first violation is the end of the run's first window: N = 30 updates after its start
    assert first == pytest.approx(onset + 2.9, abs=1e-9)
    assert first >= 500.0
    assert evidence[0]["value"] > evidence[0]["tolerance"]
    assert evidence[0]["t_s"] == onset and evidence[0]["t_end_s"] == first


def test_channel_state_of_glitches_alone_has_no_dates():
    t = np.arange(12000) * 0.1
    cs = channel_state(np.ones(12000), t, n_glitches=4, hours=1.0)
    assert cs.state == "degraded" and cs.first_violation_s is None and cs.onset_s is None


def test_glitch_count_makes_a_channel_degraded():
    t = np.arange(12000) * 0.1
    beta = np.ones(12000)
    assert channel_state(beta, t, n_glitches=4, hours=1.0)[0] == "degraded"
    assert channel_state(beta, t, n_glitches=3, hours=1.0)[0] == "serviceable"


def _series(levels: dict[str, float], t_fault: float = 500.0, seed: int = 5):
    rng = np.random.default_rng(seed)
    t = np.arange(0, 1200, 0.1)
    out = {}
    for name, level in levels.items():
        b = rng.chisquare(1, len(t))
        b[t >= t_fault] *= level
        out[name] = sensor_series(t, b)
    return out


THR = {"failed": 10.0, "degraded": 7.0}


def test_one_sensor_out_of_tolerance_is_isolated():
    series = _series({"accel_x": 30.0, "gyro_y": 1.0})
    dec = sensor_decisions(series, {k: THR for k in series}, step_s=1.0)
    assert dec["accel_x"].state == "failed"
    assert dec["gyro_y"].state == "serviceable" and dec["gyro_y"].affected_by is None
    ax = dec["accel_x"]
    # backward dates only: the F_S crossing, and the CUSUM change point before it
    assert ax.first_violation_s == ax.evidence[0]["t_s"]
    assert 480.0 <= ax.onset_s <= 520.0
    assert ax.onset_s <= ax.first_violation_s
    assert dec["gyro_y"].first_violation_s is None and dec["gyro_y"].onset_s is None


def test_several_out_of_tolerance_blame_the_largest_and_mark_the_others():
    series = _series({"accel_x": 40.0, "gyro_y": 12.0, "gyro_z": 1.0})
    dec = sensor_decisions(series, {k: THR for k in series}, step_s=1.0)
    assert dec["accel_x"].state == "failed" and not dec["accel_x"].ambiguous
    assert dec["gyro_y"].state == "serviceable" and dec["gyro_y"].affected_by == "accel_x"
    assert dec["gyro_z"].affected_by is None


def test_close_runner_up_is_ambiguous():
    series = _series({"accel_x": 30.0, "gyro_y": 28.0})
    dec = sensor_decisions(series, {k: THR for k in series}, step_s=1.0)
    primary = "accel_x" if dec["accel_x"].state == "failed" else "gyro_y"
    assert dec[primary].ambiguous


def _failed(unit: str, first: float, onset: float, span: tuple[float, float]) -> UnitDecision:
    return UnitDecision(
        unit=unit, state="failed", first_violation_s=first, onset_s=onset, violation_span_s=span
    )


def test_causal_alarm_dates_the_first_violation_and_its_change_point_the_onset():
    """Backward dates precede the fault (the smoother sees it coming); causal ones do not."""
    dec = {"accel_x": _failed("accel_x", 470.0, 430.0, (470.0, 900.0))}
    channels = {
        "gnss_vel_n": ChannelState("failed", 506.9, 504.0, []),
        "gnss_pos_n": ChannelState("failed", 2000.0, 1997.0, []),  # outside the span
        "gnss_vel_e": ChannelState("serviceable", None, None, []),
    }
    corrections = {"accel_x": [(500.1, 503.2), (1500.0, 1510.0)]}
    refine_onsets(dec, channels, window_s=120.0, corrections=corrections)
    d = dec["accel_x"]
    assert d.first_violation_s == 503.2  # the correction CUSUM alarm, not its change point
    assert d.onset_s == 500.1
    note = d.evidence[-1]
    assert note["backward_first_violation_s"] == 470.0 and note["backward_onset_s"] == 430.0
    assert note["forward_channel_violations_s"] == [506.9]
    assert note["correction_alarms_s"] == [503.2]


def test_onset_never_follows_the_first_violation():
    """A channel alarming first and a CUSUM change point earliest: each date its own minimum."""
    dec = {"accel_x": _failed("accel_x", 470.0, 430.0, (470.0, 900.0))}
    channels = {"gnss_vel_n": ChannelState("failed", 502.9, 500.0, [])}
    refine_onsets(dec, channels, window_s=120.0, corrections={"accel_x": [(499.5, 510.0)]})
    d = dec["accel_x"]
    assert (d.first_violation_s, d.onset_s) == (502.9, 499.5)
    assert d.onset_s <= d.first_violation_s


def test_estimate_envelope_alarm_dates_a_slowly_observed_fault():
    """A gyro step: no correction alarm in the span, the estimate's alarm dates it."""
    dec = {"gyro_y": _failed("gyro_y", 310.0, 250.0, (310.0, 1200.0))}
    estimates = {"gyro_y": EnvelopeTest(4.68, [(120.0, 150.0), (472.0, 535.2)])}  # 1st: outside
    refine_onsets(
        dec, {}, window_s=120.0, corrections={"gyro_y": [(560.0, 590.0)]}, estimates=estimates
    )
    d = dec["gyro_y"]
    assert (d.first_violation_s, d.onset_s) == (535.2, 472.0)
    note = d.evidence[-1]
    assert note["estimate_alarms_s"] == [535.2] and note["estimate_change_points_s"] == [472.0]
    assert note["estimate_envelope_k"] == 4.68 and note["correction_alarms_s"] == [590.0]
    # the earliest alarm wins whichever test raised it, each paired with its change point
    dec = {"gyro_y": _failed("gyro_y", 310.0, 250.0, (310.0, 1200.0))}
    refine_onsets(
        dec, {}, window_s=120.0, corrections={"gyro_y": [(430.0, 520.0)]}, estimates=estimates
    )
    assert (dec["gyro_y"].first_violation_s, dec["gyro_y"].onset_s) == (520.0, 430.0)
    # a sharper alarm first: the estimate's (coarse) change point is no onset candidate
    dec = {"gyro_y": _failed("gyro_y", 310.0, 250.0, (310.0, 1200.0))}
    refine_onsets(
        dec, {}, window_s=120.0, corrections={"gyro_y": [(505.0, 510.0)]}, estimates=estimates
    )
    assert (dec["gyro_y"].first_violation_s, dec["gyro_y"].onset_s) == (510.0, 505.0)


def test_without_causal_evidence_the_backward_dates_stand():
    dec = {"gyro_x": _failed("gyro_x", 380.0, 350.0, (380.0, 700.0))}
    refine_onsets(dec, {}, window_s=120.0, corrections={"gyro_x": [(1000.0, 1010.0)]})
    assert (dec["gyro_x"].first_violation_s, dec["gyro_x"].onset_s) == (380.0, 350.0)


def test_aiding_unit_takes_its_channels_dates_and_the_advisory_the_onset():
    channels = {
        "gnss_pos_n": ChannelState("failed", 703.0, 700.1, []),
        "gnss_pos_e": ChannelState("failed", 700.5, 697.6, []),
        "gnss_vel_n": ChannelState("degraded", 600.0, 597.0, []),  # a milder state: not dated
        "baro_alt": ChannelState("serviceable", None, None, []),
    }
    units = aiding_decisions(channels, {})
    g = units["gnss"]
    assert g.state == "failed"
    assert (g.first_violation_s, g.onset_s) == (700.5, 697.6)
    assert units["baro"].first_violation_s is None and units["baro"].onset_s is None
    (adv,) = advisories(units, imu_serial=None, gnss_serial="G1")
    assert adv["sensor"] == "gnss" and "from about t = 698 s" in adv["text"]


def test_onset_refinement_finds_the_step():
    series = _series({"accel_x": 20.0}, t_fault=700.0)["accel_x"]
    crossing = float(series.t_grid[np.argmax(series.F_s > THR["failed"])])
    assert crossing > 700.0
    assert 695.0 <= onset_time(series, crossing, allowance=5.5) <= 705.0


def test_gumbel_thresholds_recover_known_quantiles():
    loc, scale = 4.0, 1.5
    sample = gumbel_r.rvs(loc, scale, size=400, random_state=np.random.default_rng(6))
    thr = thresholds_from_maxima({"accel_x": sample})["accel_x"]
    true_f = gumbel_r.isf(1e-3, loc, scale)
    # the fitted quantile's sampling error at n = 400 is about 5 %
    assert thr["failed"] == pytest.approx(true_f, rel=0.15)
    assert thr["degraded"] < thr["failed"]
    with pytest.raises(ValueError, match="needs >= 10"):
        thresholds_from_maxima({"accel_x": [1.0, 2.0]})
