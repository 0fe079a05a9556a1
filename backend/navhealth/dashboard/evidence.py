"""The report's evidence as short sentences for the flight page's decision table (pure).

A report entry's ``evidence`` is a list of dicts (docs/report-v1.md): statistics
``{statistic, value, tolerance, t_s, level}`` (channel windows add ``t_end_s``, ``windows``,
``channel``) and notes ``{note, ...}`` whose other fields are times, lists of times or counts.
Each item becomes one line: a statistic as "F_S = 518 > 13 (failed tolerance) at t = 120 s",
a note as its words, with its fields summarised beneath it (a list of alarm times as its
count, first and last, never hundreds of raw floats). The words are the page's language; a
note or statistic the dashboard does not know is shown as the report wrote it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

__all__ = ["evidence_lines", "fmt_time", "fmt_value", "tolerance_rows"]

#: tolerance keys of report entries -> symbol (F_S ones are named by their state)
TOLERANCE_SYMBOLS = {"gamma2": "γ²", "eta2_N": "η²_N", "beta_gross": "β_gross", "N": "N"}

#: notes of the diagnosis -> i18n key (the report's English words are the fallback)
NOTE_KEYS = {
    "dated by causal (forward) evidence": "ev_note_causal",
    "explained by an IMU sensor failure": "ev_note_imu_failure",
    "explained by GNSS position glitches in the violation span": "ev_note_gnss_glitches",
}
#: notes with a name in them (diagnostics.decision, .isolation, cycle) -> i18n key
NOTE_PATTERNS = [
    (re.compile(r"^explained by (?P<other>\w+) \(smeared through coupling\)$"),
     "ev_note_smeared"),
    (re.compile(r"^explained by (?P<other>\w+): back in tolerance with its fault modelled$"),
     "ev_note_cleared"),
    (re.compile(r"^explained by (?P<other>\w+): still out of tolerance with the faults found "
                r"modelled, but a fault of its own gains too little likelihood$"),
     "ev_note_unexplained"),
    (re.compile(r"^still out of tolerance with the fault of (?P<other>[\w, ]+) modelled$"),
     "ev_note_still_out"),
    (re.compile(r"^GNSS (?P<other>\w+) channels in error: explains the flight better than any "
                r"IMU fault$"),
     "ev_note_gnss_channels"),
]  # fmt: skip
#: statistics with words of their own -> i18n key
STATISTIC_KEYS = {
    "fault-hypothesis log-likelihood gain": "ev_stat_loglik",
    "glitches": "ev_stat_glitches",
}
#: the fields of notes -> i18n key of their label
FIELD_KEYS = {
    "backward_first_violation_s": "ev_backward_first",
    "backward_onset_s": "ev_backward_onset",
    "forward_channel_violations_s": "ev_forward_violations",
    "forward_channel_onsets_s": "ev_forward_onsets",
    "correction_alarms_s": "ev_correction_alarms",
    "correction_change_points_s": "ev_correction_changes",
    "estimate_alarms_s": "ev_estimate_alarms",
    "estimate_change_points_s": "ev_estimate_changes",
    "estimate_envelope_k": "ev_envelope_k",
    "state": "ev_own_state",
    "position_glitches": "ev_position_glitches",
    "loglik_gain": "ev_loglik_gain",
    "loglik_gain_needed": "ev_loglik_gain_needed",
    "previous_state": "ev_previous_state",
    "channel": "channel",
}


def fmt_value(v: Any) -> str:
    """A statistic's value: three significant digits (``—`` when missing, ``∞`` when infinite)."""
    if v is None or isinstance(v, bool):
        return "—" if v is None else str(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return "∞" if v > 0 else "—"
        return f"{v:.3g}"
    return str(v)


def fmt_time(t: Any) -> str:
    """A time since the start: one decimal (a filter epoch at 10 Hz GNSS), whole seconds from
    10 000 s."""
    if not isinstance(t, int | float) or isinstance(t, bool) or not math.isfinite(t):
        return "—"
    return f"{t:.0f}" if abs(t) >= 10_000 else f"{t:.1f}"


def evidence_lines(
    evidence: Sequence[Mapping[str, Any]],
    t: Callable[..., str],
    state: Callable[[str | None], str],
) -> list[dict[str, Any]]:
    """One ``{"text": sentence, "details": [short strings]}`` per evidence item.

    Parameters
    ----------
    evidence : sequence of mapping
        A report entry's ``evidence``.
    t : callable
        The page's translator (:func:`navhealth.dashboard.i18n.translator`).
    state : callable
        The state's name in the page's language.
    """
    out = []
    for item in evidence:
        if not isinstance(item, Mapping):
            out.append({"text": str(item), "details": []})
        elif "statistic" in item:
            out.append({"text": _statistic(item, t, state), "details": []})
        else:
            out.append(_note(item, t, state))
    return out


def _statistic(item: Mapping[str, Any], t: Callable[..., str], state: Callable) -> str:
    name = str(item.get("statistic"))
    name = t(STATISTIC_KEYS[name]) if name in STATISTIC_KEYS else name
    value, tol = item.get("value"), item.get("tolerance")
    text = f"{name} = {fmt_value(value)}"
    if isinstance(tol, int | float) and isinstance(value, int | float):
        text += f" {'>' if value > tol else '≤'} {fmt_value(tol)}"
        if item.get("level"):
            text += f" ({t('ev_tolerance_of', level=state(item['level']))})"
    if "t_end_s" in item and item.get("t_s") is not None:
        text += " " + t("ev_span", a=fmt_time(item["t_s"]), b=fmt_time(item["t_end_s"]))
    elif item.get("t_s") is not None:
        text += " " + t("ev_at", t=fmt_time(item["t_s"]))
    if item.get("windows"):
        text += ", " + t("ev_windows", n=item["windows"])
    if item.get("channel"):
        text = f"{item['channel']}: {text}"
    return text


def _note(item: Mapping[str, Any], t: Callable[..., str], state: Callable) -> dict[str, Any]:
    note = str(item.get("note", ""))
    if note in NOTE_KEYS:
        text = t(NOTE_KEYS[note])
    else:
        text = note
        for pattern, key in NOTE_PATTERNS:
            if m := pattern.match(note):
                other = m.group("other")
                if key == "ev_note_gnss_channels":
                    other = t(f"ev_channel_{other}") if other in ("position", "velocity") else other
                text = t(key, other=other)
                break
    if item.get("channel") and "note" in item:
        text = f"{item['channel']}: {text}"
    details = []
    for key, v in item.items():
        if key in ("note", "channel") and "note" in item:
            continue
        label = t(FIELD_KEYS[key]) if key in FIELD_KEYS else key.replace("_", " ")
        details.append(f"{label}: {_field(key, v, t, state)}")
    return {"text": text or "—", "details": details}


def _field(key: str, v: Any, t: Callable[..., str], state: Callable) -> str:
    if key in ("state", "previous_state"):
        return state(v)
    is_time = key.endswith("_s")
    if isinstance(v, list | tuple):
        nums = [x for x in v if isinstance(x, int | float) and not isinstance(x, bool)]
        if not v:
            return t("none")
        if len(nums) != len(v):
            return ", ".join(str(x) for x in v[:5]) + (" …" if len(v) > 5 else "")
        f = fmt_time if is_time else fmt_value
        unit = f" {t('unit_s')}" if is_time else ""
        if len(nums) <= 3:
            return ", ".join(f(x) for x in nums) + unit
        return t("ev_list", n=len(nums), a=f(min(nums)) + unit, b=f(max(nums)) + unit)
    if is_time and isinstance(v, int | float):
        return f"{fmt_time(v)} {t('unit_s')}"
    return fmt_value(v)


def tolerance_rows(
    tolerances: Mapping[str, Any], state: Callable[[str | None], str]
) -> list[tuple[str, str]]:
    """``(label, value)`` per tolerance of a report entry: ``F_S_failed`` is "F_S, failed"
    (the state in the page's language), ``gamma2`` is "γ²"; other keys as written."""
    out = []
    for key, v in tolerances.items():
        if key.startswith("F_S_") and key[4:] in ("failed", "degraded"):
            label = f"F_S, {state(key[4:])}"
        else:
            label = TOLERANCE_SYMBOLS.get(key, key)
        out.append((label, fmt_value(v)))
    return out
