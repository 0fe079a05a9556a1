"""Grade presets: selectable by name, valid, ordered by grade, mid-grade unchanged."""

from __future__ import annotations

import pytest

from navhealth.sensor_model import DEFAULT_PRESET, PRESETS, SENSORS, load_model, preset

GRADES = ["mems-consumer", "mems-industrial", "tactical", "navigation"]


def test_mid_grade_is_the_contract_default():
    m = load_model("mid-grade")
    assert DEFAULT_PRESET == "mid-grade"
    assert m.accel.x.bias_sigma == 1e-3 and m.accel.x.noise_density == 1e-3
    assert m.gyro.x.bias_sigma == 4.8e-7 and m.gyro.x.noise_density == 1.45e-6
    assert m.gnss.pos_sigma_m == (1.5, 1.5, 3.0)


@pytest.mark.parametrize("name", GRADES)
def test_grade_presets_load_by_name(name):
    m = load_model(name)
    assert m.name == name and name in PRESETS
    for s in SENSORS:
        ax = m.axis(s)
        assert ax.bias_sigma > 0 and ax.tau_s > 0 and ax.noise_density > 0
    assert preset(name).to_dict() == m.to_dict()


def test_grades_are_ordered():
    # better grade -> smaller gyro bias and angle random walk (datasheet classes)
    bias = [load_model(n).gyro.x.bias_sigma for n in GRADES]
    arw = [load_model(n).gyro.x.noise_density for n in GRADES]
    assert bias == sorted(bias, reverse=True)
    assert arw == sorted(arw, reverse=True)


def test_datasheet_figures_in_si():
    # HG9900 class: 0.003 deg/h bias, 0.002 deg/sqrt(h) ARW; MPU-6000 class 0.01 deg/s/sqrt(Hz)
    import math

    nav = load_model("navigation").gyro.x
    assert nav.bias_sigma == pytest.approx(math.radians(0.003) / 3600, rel=0.01)
    assert nav.noise_density == pytest.approx(math.radians(0.002) / 60, rel=0.01)
    cons = load_model("mems-consumer").gyro.x
    assert cons.noise_density == pytest.approx(math.radians(0.01), rel=0.01)
