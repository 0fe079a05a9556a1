"""The flight figures' words in the page's language (pure).

:mod:`.figures` builds its figures in English (``navhealth analyze --plots`` writes them so);
the flight page passes each through :func:`translate_figure`, which rewrites the title, the
axis titles, the trace names and the annotations by the forms :mod:`.figures` writes, keeping
their numbers and names. A text of a form not known here stays as written.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

__all__ = ["translate_figure", "translate_text"]

_UNITS_RU = {"m/s²": "м/с²", "°/h": "°/ч", "s": "с"}


def _unit(u: str) -> str:
    return _UNITS_RU.get(u, u)


#: (pattern, Russian with {groups}) in the order tried; ``{state:N}`` names group N as a state
_RU: list[tuple[re.Pattern[str], str]] = [
    (re.compile(r"^(\w+): error estimate \((\w+)\)$"), "{1}: оценка ошибки ({state:2})"),
    (re.compile(r"^(\w+): backward statistics \((\w+)\)$"),
     "{1}: статистики обратного прохода ({state:2})"),
    (re.compile(r"^(\w+): forward statistics \((\w+)\)$"),
     "{1}: статистики прямого прохода ({state:2})"),
    (re.compile(r"^(\w+): correlation function$"), "{1}: корреляционная функция"),
    (re.compile(r"^time since start \[s\]$"), "время от начала [с]"),
    (re.compile(r"^error \[(.+)\]$"), "ошибка [{unit:1}]"),
    (re.compile(r"^lag τ \[s\]$"), "сдвиг τ [с]"),
    (re.compile(r"^R\(τ\) \[\((.+)\)²\]$"), "R(τ) [({unit:1})²]"),
    (re.compile(r"^β_S, F_S \(log\)$"), "β_S, F_S (лог. шкала)"),
    (re.compile(r"^β, F \(log\)$"), "β, F (лог. шкала)"),
    (re.compile(r"^forward \(filtered\)$"), "прямой проход (фильтр)"),
    (re.compile(r"^smoothed \(mean per s\)$"), "сглаженная (среднее за секунду)"),
    (re.compile(r"^smoothed$"), "сглаженная"),
    (re.compile(r"^a-priori model$"), "априорная модель"),
    (re.compile(r"^a-priori ±σ$"), "априорная ±σ"),
    (re.compile(r"^a-priori model: τ = (\S+) s$"), "априорная модель: τ = {1} с"),
    (re.compile(r"^identified: τ = (\S+) s$"), "идентифицированная: τ = {1} с"),
    (re.compile(r"^(.+) \+σ$"), "{text:1} +σ"),
    (re.compile(r"^(.+) ±σ$"), "{text:1} ±σ"),
    (re.compile(r"^first violation$"), "первое нарушение"),
    (re.compile(r"^onset \(est\.\)$"), "начало (оценка)"),
    (re.compile(r"^first violation (\S+) s$"), "первое нарушение {1} с"),
    (re.compile(r"^onset \(est\.\) (\S+) s$"), "начало (оценка) {1} с"),
    (re.compile(r"^β_S \(max per bin\)$"), "β_S (максимум за интервал)"),
    (re.compile(r"^β \(max per bin\)$"), "β (максимум за интервал)"),
    (re.compile(r"^F_S \(window\)$"), "F_S (окно)"),
    (re.compile(r"^F_S max \(window\)$"), "F_S, максимум (окно)"),
    (re.compile(r"^(degraded|failed) tolerance (\S+)$"), "допуск «{state:1}» {2}"),
    (re.compile(r"^glitch \(β > β_gross\)$"), "выброс (β > β_gross)"),
    (re.compile(r"^empirical R̂\(τ\)$"), "эмпирическая R̂(τ)"),
]  # fmt: skip
_FIELD = re.compile(r"\{(?:(state|unit|text):)?(\d+)\}")


def translate_text(text: str, lang: str, state: Callable[[str | None], str]) -> str:
    """One text of a flight figure in ``lang`` (unchanged in English or when not known)."""
    if lang != "ru" or not text:
        return text
    for pattern, template in _RU:
        found = pattern.match(text)
        if found is not None:
            return _fill(template, found, lang, state)
    return text


def _fill(template: str, m: re.Match[str], lang: str, state: Callable[[str | None], str]) -> str:
    """``template`` with its ``{N}`` / ``{kind:N}`` fields from the groups of ``m``."""

    def field(f: re.Match[str]) -> str:
        kind, g = f.group(1), m.group(int(f.group(2)))
        if kind == "state":
            return state(g)
        if kind == "unit":
            return _unit(g)
        if kind == "text":
            return translate_text(g, lang, state)
        return g

    return _FIELD.sub(field, template)


def translate_figure(fig: dict[str, Any], lang: str, state: Callable[[str | None], str]) -> dict:
    """``fig`` with its visible words in ``lang`` (changed in place and returned)."""
    if lang != "ru" or not fig:
        return fig

    def tr(holder: dict[str, Any] | None, key: str = "text") -> None:
        if isinstance(holder, dict) and isinstance(holder.get(key), str):
            holder[key] = translate_text(holder[key], lang, state)

    layout = fig.get("layout") or {}
    tr(layout.get("title"))
    for axis in ("xaxis", "yaxis"):
        tr((layout.get(axis) or {}).get("title"))
    for a in layout.get("annotations") or []:
        tr(a)
    for trace in fig.get("data") or []:
        tr(trace, "name")
    return fig
