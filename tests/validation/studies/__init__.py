"""The validation studies, in the order they run and appear in docs/validation.md."""

from studies import (
    accuracy,
    consistency,
    failure_case,
    false_alarms,
    false_alarms_by_rate,
    glitches,
    identification,
    prognosis,
    sensitivity,
)

STUDIES = {
    m.NAME: m
    for m in (consistency, accuracy, false_alarms, false_alarms_by_rate, failure_case,
              sensitivity, glitches, identification, prognosis)
}  # fmt: skip
