"""Fault specifications: parsing, sigma resolution, and the exact step/ramp integrals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navhealth.sensor_model import default_model
from navhealth.simulation.faults import (
    FaultSpec,
    hold_frozen,
    interval_integral,
    parse_fault,
    resolve_magnitude,
    sampled_offset,
    stuck_mask,
)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("accel_x:step:500:1e-3", FaultSpec("accel_x", "step", 500.0, 1e-3, False, None)),
        ("gyro_z:ramp:100.5:20sigma:60", FaultSpec("gyro_z", "ramp", 100.5, 20.0, True, 60.0)),
        ("gnss_pos:spikes:600:50", FaultSpec("gnss_pos", "spikes", 600.0, 50.0, False, None)),
        ("accel_y:stuck:10:", FaultSpec("accel_y", "stuck", 10.0, None, False, None)),
        ("accel_y:stuck:10", FaultSpec("accel_y", "stuck", 10.0, None, False, None)),
        ("gyro_x:tau:0:1000", FaultSpec("gyro_x", "tau", 0.0, 1000.0, False, None)),
        ("baro:noise:5:3:20", FaultSpec("baro", "noise", 5.0, 3.0, False, 20.0)),
        (" accel_z:STEP:1:-2.5sigma ", FaultSpec("accel_z", "step", 1.0, -2.5, True, None)),
        ("accel_x:scale:500:0.01", FaultSpec("accel_x", "scale", 500.0, 0.01, False, None)),
        ("gyro_z:scale:5:-250ppm:60", FaultSpec("gyro_z", "scale", 5.0, -250e-6, False, 60.0)),
    ],
)
def test_parse_fault(text, expected):
    assert parse_fault(text) == expected


def test_spikes_default_to_ten_seconds_others_are_open_ended():
    assert parse_fault("gnss_pos:spikes:600:50").end_s == 610.0
    assert parse_fault("gnss_pos:spikes:600:50:3").end_s == 603.0
    assert math.isinf(parse_fault("accel_x:step:600:1").end_s)


def test_unknown_kind_message_names_the_fault_and_the_choices():
    with pytest.raises(ValueError) as err:
        parse_fault("accel_x:boom:500:1")
    assert str(err.value) == (
        "fault 'accel_x:boom:500:1': unknown kind 'boom'; "
        "expected one of step, ramp, noise, stuck, spikes, tau, scale"
    )


@pytest.mark.parametrize(
    ("text", "part"),
    [
        ("accel_q:step:500:1", "unknown sensor 'accel_q'"),
        ("accel_x:step:soon:1", "start 'soon' is not a number"),
        ("accel_x:step:-1:1", "start -1.0 must be a time >= 0 s"),
        ("accel_x:step:5:big", "magnitude 'big' is not a number"),
        ("accel_x:step:5:xsigma", "magnitude 'x' is not a number"),
        ("accel_x:step:5:inf", "must be finite"),
        ("accel_x:step:5", "kind 'step' needs a magnitude"),
        ("accel_x:step:5:1:0", "duration 0.0 must be > 0 s"),
        ("accel_x:step:5:1:long", "duration 'long' is not a number"),
        ("accel_x:spikes:5:1", "kind 'spikes' does not apply to accel_x"),
        ("gnss_pos:tau:5:100", "kind 'tau' does not apply to gnss_pos"),
        ("gyro_x:tau:5:3sigma", "not a multiple of sigma"),
        ("gyro_x:tau:5:-3", "correlation time -3.0 must be > 0 s"),
        ("gyro_x:noise:5:2sigma", "dimensionless factor"),
        ("gyro_x:noise:5:-2", "noise factor -2.0 must be >= 0"),
        ("gyro_x:scale:5:2sigma", "a fraction or ppm"),
        ("gyro_x:scale:5:-1", "must be > -1"),
        ("gyro_x:step:5:100ppm", "only a scale magnitude may be given in ppm"),
        ("gnss_vel:scale:5:0.01", "kind 'scale' does not apply to gnss_vel"),
        ("accel_x:step", "expected SENSOR:KIND:START:MAG[:DURATION], got 2 parts"),
        ("accel_x:step:1:2:3:4", "got 6 parts"),
    ],
)
def test_parse_fault_errors_name_the_bad_part(text, part):
    with pytest.raises(ValueError) as err:
        parse_fault(text)
    assert str(err.value).startswith(f"fault {text!r}: ")
    assert part in str(err.value)


def test_faultspec_validates_when_built_in_code():
    with pytest.raises(ValueError, match="unknown kind 'boom'"):
        FaultSpec("accel_x", "boom", 1.0, 1.0)


def test_sigma_magnitudes_resolve_against_the_model():
    m = default_model()
    assert resolve_magnitude(parse_fault("accel_x:step:0:20sigma"), m) == pytest.approx([20e-3])
    assert resolve_magnitude(parse_fault("gyro_y:ramp:0:2sigma"), m) == pytest.approx([9.6e-7])
    np.testing.assert_allclose(
        resolve_magnitude(parse_fault("gnss_pos:spikes:0:2sigma"), m), [3.0, 3.0, 6.0]
    )
    np.testing.assert_allclose(
        resolve_magnitude(parse_fault("gnss_vel:step:0:1sigma"), m), [0.05, 0.05, 0.08]
    )
    assert resolve_magnitude(parse_fault("baro:step:0:3sigma"), m) == pytest.approx([30.0])
    np.testing.assert_allclose(resolve_magnitude(parse_fault("gnss_pos:step:0:7"), m), [7, 7, 7])
    assert np.isnan(resolve_magnitude(parse_fault("accel_x:stuck:0"), m)).all()


@pytest.mark.parametrize("text", ["accel_x:step:1.234:0.7:2.5", "accel_x:ramp:1.234:0.7:2.5"])
def test_interval_integral_equals_dense_quadrature(text):
    spec = parse_fault(text)
    rng = np.random.default_rng(1)
    lo = np.sort(rng.uniform(0.0, 5.0, 200))
    lo = np.concatenate([lo, [1.2, 1.23, 3.7, 3.73, 0.0, 4.0]])  # straddling start and end
    hi = lo + rng.uniform(0.001, 0.05, lo.size)
    hi[-6:] = [1.24, 1.25, 3.74, 3.75, 0.5, 4.5]
    s = np.linspace(0.0, 1.0, 200_001)
    for a, b, got in zip(lo, hi, interval_integral(spec, 0.7, lo, hi), strict=True):
        tt = a + (b - a) * s
        on = (tt >= 1.234) & (tt < 1.234 + 2.5)
        f = np.where(on, 0.7 if spec.kind == "step" else 0.7 * (tt - 1.234), 0.0)
        ref = np.trapezoid(f, tt)
        # trapezoid error at a jump J of the integrand: J h / 2 with h = (b - a) / 2e5
        jump = max(1.0, float(np.abs(f).max()))
        assert got == pytest.approx(ref, abs=3e-6 * jump * (b - a)), (a, b)


def test_sampled_offset_and_nothing_before_start():
    t = np.array([0.0, 0.9, 1.0, 1.5, 2.0, 3.0])
    step = sampled_offset(parse_fault("gnss_vel:step:1:2:1"), np.array([2.0, 3.0, 4.0]), t)
    np.testing.assert_array_equal(step[:, 0], [0, 0, 2, 2, 0, 0])
    np.testing.assert_array_equal(step[:, 2], [0, 0, 4, 4, 0, 0])
    ramp = sampled_offset(parse_fault("baro:ramp:1:2"), np.array([2.0]), t)
    np.testing.assert_allclose(ramp[:, 0], [0, 0, 0, 1, 2, 4])


def test_hold_frozen_repeats_the_value_at_start():
    t = np.arange(10.0)
    v = t**2
    frozen = stuck_mask(parse_fault("baro:stuck:3::4"), t)  # frozen on (3, 7)
    np.testing.assert_array_equal(frozen, (t > 3) & (t < 7))
    np.testing.assert_array_equal(hold_frozen(v, frozen), [0, 1, 4, 9, 9, 9, 9, 49, 64, 81])
    two_d = np.column_stack([v, -v])
    np.testing.assert_array_equal(hold_frozen(two_d, frozen)[5], [9, -9])
