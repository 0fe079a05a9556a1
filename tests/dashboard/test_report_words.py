"""The report's English sentences in Russian: advisories (numbers, serials, statistic kept),
identification reasons and insufficient-data reasons; unknown forms stay as written."""

from __future__ import annotations

import re

from navhealth.dashboard.i18n import state_name
from navhealth.dashboard.report_words import (
    advisory_text,
    identification_reason,
    insufficient_reason,
)


def _ru(s):
    return state_name("ru", s)


def test_advisories_in_russian():
    en = (
        "Accelerometer X of IMU IMU-SIM-0001 failed from about t = 198 s (F_S 518 > 13): "
        "replace the IMU or send it for repair; re-run calibration after replacement."
    )
    assert advisory_text(en, "en", _ru) == en
    assert advisory_text(en, "ru", _ru) == (
        "Акселерометр X БИНС IMU-SIM-0001: неисправен примерно с t = 198 с (F_S 518 > 13). "
        "Замените БИНС или отправьте её в ремонт; после замены повторите калибровку."
    )
    deg = (
        "Gyro Z degraded from t = 40 s: schedule a calibration check and watch its trend on "
        "the next flights. Isolation is ambiguous: verify with a bench test."
    )
    ru = advisory_text(deg, "ru", _ru)
    assert ru.startswith("Гироскоп Z: работоспособен с t = 40 с.")
    assert ru.endswith("Локализация неоднозначна: проверьте на стенде.")
    gnss = (
        "GNSS receiver GN-7 out of tolerance from about t = 12 s (F(N=30) 21 > 1.77): inspect "
        "the antenna, cabling and receiver; its fixes were down-weighted while out of tolerance."
    )
    assert advisory_text(gnss, "ru", _ru).startswith(
        "Приёмник GNSS GN-7: вне допуска примерно с t = 12 с (F(N=30) 21 > 1.77). Осмотрите"
    )
    odd = "Accelerometer X failed: recalibrate in the hangar."  # a form not known here
    assert advisory_text(odd, "ru", _ru) == odd


def test_reasons_in_russian():
    assert identification_reason("too few usable samples (M = 13 < 20)", "ru") == (
        "слишком мало пригодных отсчётов (M = 13 < 20)"
    )
    assert (
        identification_reason(
            "short record: T = 1.5 tau; interval unbounded above (long tau not excluded)", "ru"
        )
        == "короткая запись: T = 1.5 τ; интервал не ограничен сверху (большое τ не исключено)"
    )
    assert identification_reason(None, "ru") is None
    assert (
        insufficient_reason(
            "gnss_vel_n: 31 updates, fewer than the 120 (4 windows of N = 30) "
            "its failed rule needs",
            "ru",
        )
        == "gnss_vel_n: обновлений 31, меньше 120 (4 окна по N = 30), нужных правилу «неисправен»"
    )


def test_tolerance_warnings_in_russian():
    """Every form of the report's tolerance warnings (diagnostics.tolerances) has Russian."""
    from navhealth.dashboard.report_words import warning_text
    from navhealth.diagnostics.profile import FlightProfile
    from navhealth.diagnostics.tolerances import tolerances_for
    from navhealth.sensor_model import preset

    mid = preset("mid-grade")
    warnings = [
        *tolerances_for(mid, FlightProfile(400.0, 1.0, "helicopter"))["warnings"],
        *tolerances_for(mid.with_taus({"gyro_x": 900.0}), FlightProfile(100.0, 10.0))["warnings"],
    ]
    assert len(warnings) == 4
    for w in warnings:
        assert warning_text(w, "en") == w
        ru = warning_text(w, "ru")
        assert ru.startswith("допуски (поставляемая калибровка"), ru
        # as the page check counts them: tokens with digits (fingerprints) or "-" are names
        tokens = re.findall(r"[\w\-]+", ru)
        words = [x for x in tokens if re.fullmatch(r"[A-Za-z]{2,}", x)]
        assert not words, (w, ru)
    assert "ГНСС 1 Гц, а допуски откалиброваны при 10 Гц" in warning_text(warnings[0], "ru")
    # the service's note on the calibration job it queued, and the earlier model's source
    job = (
        "the calibration of model 0123abcd4567ef89 for imu50-gnss5-maneuvering (job calj_1a2b) is"
        " queued; flights analysed after it has succeeded are judged under it"
    )
    ru = warning_text(job, "ru")
    assert ru.startswith("калибровка модели 0123abcd4567ef89 для профиля imu50-gnss5-maneuvering")
    assert "в очереди" in ru
    assert not [x for x in re.findall(r"[\w\-]+", ru) if re.fullmatch(r"[A-Za-z]{2,}", x)], ru
    failed = job.replace(" is queued; flights analysed after it has succeeded are judged under it",
                         " failed: boom; an admin can retry it on the jobs page")  # fmt: skip
    assert warning_text(failed, "ru").endswith(
        "boom; администратор может повторить её на странице задач"
    )
    gone = job.replace(
        " is queued; flights analysed after it has succeeded are judged under it",
        " succeeded but its block is not in this worker's calibration cache (every worker must"
        " share NAVHEALTH_DATA_DIR); an admin can retry it on the jobs page",
    )
    assert "её блока нет в кэше" in warning_text(gone, "ru")
    earlier = (
        "tolerances (cached calibration of an earlier model /d/x.json) not calibrated for this"
        " flight: the sensor model differs from the one the tolerances were calibrated for"
        " (aa vs bb: a tuned or edited model needs its own calibration)"
    )
    assert warning_text(earlier, "ru").startswith("допуски (калибровка более ранней модели из кэша")
    odd = "tolerances (model) not calibrated for this flight: the moon was full"
    assert warning_text(odd, "ru").endswith("the moon was full")  # unknown form kept as written


def _english(ru: str) -> list[str]:
    """Latin words left (acronyms such as GNSS and names with digits or "_" are names)."""
    tokens = re.findall(r"[\w\-^/]+", ru)
    return [x for x in tokens if re.fullmatch(r"[A-Za-z]{2,}", x) and not x.isupper()]


def test_every_fault_advisory_in_russian():
    """The advisories the diagnosis writes for each fault kind (diagnostics.advisories), with
    a second fault and an ambiguous isolation, all rendered in Russian."""
    from navhealth.diagnostics.advisories import advisories
    from navhealth.diagnostics.decision import UnitDecision

    faults = [
        {"kind": "step", "magnitude": 0.0066, "unit": "m/s^2", "magnitude_sigma": 7.0},
        {"kind": "step", "magnitude": 0.2, "unit": "rad/s", "magnitude_sigma": 2000.0},
        {"kind": "ramp", "magnitude": 2e-8, "unit": "rad/s^2"},
        {"kind": "stuck", "magnitude": 0.43, "unit": "m/s^2", "magnitude_sigma": 430.0},
        {"kind": "noise", "magnitude": 9.9, "unit": "1"},
        None,
    ]
    decisions = {}
    for i, fault in enumerate(faults):
        name = ("accel_x", "gyro_y", "gyro_z", "accel_y", "accel_z", "gyro_x")[i]
        decisions[name] = UnitDecision(
            unit=name, state="failed" if i % 2 == 0 else "degraded", onset_s=100.0 + i,
            secondary_to="accel_x" if i == 2 else None, ambiguous=i == 4, fault=fault,
            evidence=[{"statistic": "F_S", "value": 40.0, "tolerance": 13.0}],
        )  # fmt: skip
    for channel in ("velocity", "position"):
        decisions[f"gnss-{channel}"] = UnitDecision(
            unit="gnss", state="failed", onset_s=500.0,
            fault={"kind": "step", "channel": channel, "magnitude": 0.08, "unit": "m/s"},
        )  # fmt: skip
    texts = []
    for key, d in decisions.items():
        texts += [a["text"] for a in advisories({key.split("-")[0]: d}, imu_serial="I-1",
                                                  gnss_serial="G-1")]  # fmt: skip
    assert len(texts) == 8
    for en in texts:
        ru = advisory_text(en, "ru", _ru)
        assert ru != en and not _english(ru), (en, ru)
