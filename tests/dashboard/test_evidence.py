"""The report's evidence as short sentences: statistic, value, tolerance, time; notes with their
lists of alarm times summarised (count, first, last), in English and Russian."""

from __future__ import annotations

from navhealth.dashboard.evidence import evidence_lines, fmt_time, tolerance_rows
from navhealth.dashboard.i18n import state_name, translator

# as a 30 sigma accelerometer step writes them (navhealth analyze, docs/report-v1.md)
EVIDENCE = [
    {
        "statistic": "F_S",
        "value": 518.2460462327108,
        "tolerance": 12.967857927209923,
        "t_s": 120.0,
        "level": "failed",
    },
    {"statistic": "fault-hypothesis log-likelihood gain", "value": 1435.6120467439014},
    {
        "note": "dated by causal (forward) evidence",
        "backward_first_violation_s": 120.0,
        "backward_onset_s": 0.0,
        "forward_channel_violations_s": [203.8, 209.8],
        "correction_alarms_s": [205.6 + 1.3 * k for k in range(32)],
        "estimate_envelope_k": 4.76482838837589,
    },
    {"note": "explained by accel_x (smeared through coupling)", "state": "failed"},
    {
        "statistic": "F(N=30)",
        "value": 20.984024047851562,
        "tolerance": 1.7745966692414834,
        "t_s": 198.0,
        "t_end_s": 203.8,
        "windows": 4,
        "channel": "gnss_vel_n",
    },
    {"channel": "gnss_vel_n", "note": "explained by an IMU sensor failure"},
]


def _lines(lang):
    return evidence_lines(EVIDENCE, translator(lang), lambda s: state_name(lang, s))


def test_evidence_reads_as_sentences():
    lines = _lines("en")
    assert [ln["text"] for ln in lines] == [
        "F_S = 518 > 13 (failed tolerance) at t = 120.0 s",
        "fault-hypothesis log-likelihood gain = 1.44e+03",
        "dated by causal (forward) evidence",
        "explained by accel_x (smeared through coupling)",
        "gnss_vel_n: F(N=30) = 21 > 1.77 from t = 198.0 to 203.8 s, 4 windows",
        "gnss_vel_n: explained by an IMU sensor failure",
    ]
    assert lines[2]["details"] == [
        "backward first violation: 120.0 s",
        "backward onset: 0.0 s",
        "forward channel violations: 203.8, 209.8 s",
        "correction CUSUM alarms: 32 (first 205.6 s, last 245.9 s)",
        "envelope k: 4.76",
    ]
    assert lines[3]["details"] == ["on its own statistic: failed"]
    assert lines[5]["details"] == []
    # no raw float of the report survives in the text
    text = " ".join(ln["text"] + " ".join(ln["details"]) for ln in lines)
    assert "518.246" not in text and "205.6, 206.9" not in text


def test_evidence_in_russian_with_plural_windows():
    lines = _lines("ru")
    assert lines[0]["text"] == "F_S = 518 > 13 (допуск «неисправен») при t = 120.0 с"
    assert lines[4]["text"].endswith("с t = 198.0 по 203.8 с, 4 окна")
    assert lines[3]["text"] == "объясняется отказом accel_x (перенос через взаимосвязи)"
    assert (
        lines[2]["details"][3]
        == "срабатывания CUSUM поправок: 32 (первое 205.6 с, последнее 245.9 с)"
    )
    ev = [{**EVIDENCE[4], "windows": 5}]
    assert _lines_of(ev, "ru")[0]["text"].endswith("5 окон")
    assert _lines_of([{**EVIDENCE[4], "windows": 1}], "en")[0]["text"].endswith("1 window")


def _lines_of(ev, lang):
    return evidence_lines(ev, translator(lang), lambda s: state_name(lang, s))


def test_unknown_items_are_shown_as_written():
    lines = _lines_of([{"note": "a new kind of note", "magnitude_sigma": 12.5}, "plain"], "en")
    assert lines[0] == {"text": "a new kind of note", "details": ["magnitude sigma: 12.5"]}
    assert lines[1]["text"] == "plain"
    assert fmt_time(None) == "—" and fmt_time(12345.6) == "12346"


def test_tolerance_rows_name_states_in_the_pages_language():
    tol = {"F_S_failed": 12.967857927209923, "F_S_degraded": 11.06, "eta2_N": 1.7746}
    assert tolerance_rows(tol, lambda s: state_name("ru", s)) == [
        ("F_S, неисправен", "13"),
        ("F_S, работоспособен", "11.1"),
        ("η²_N", "1.77"),
    ]
