"""Russian for the sentences a report carries in English (pure): advisories, the reasons an
identification gave no estimate, the reasons for ``insufficient_data``.

The report is the contract and stays English; the dashboard renders its sentences in the
page's language. Each form the diagnosis writes is matched by a pattern whose numbers and
names are carried over; a sentence of a form not known here is shown as the report wrote
it (English, never dropped), and the dashboard's Russian test names it.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

__all__ = [
    "advisory_text",
    "identification_reason",
    "insufficient_reason",
    "model_updated_text",
    "warning_text",
]

#: a replacement: a template, or a function of the match
_Repl = str | Callable[[re.Match[str]], str]
_AXIS_RU = {"Accelerometer": "Акселерометр", "Gyro": "Гироскоп"}
_ADVISORY = re.compile(
    r"^(?P<word>Accelerometer|Gyro) (?P<axis>[XYZ])(?: of IMU (?P<serial>.+?))? "
    r"(?P<state>failed|degraded)(?P<when> from (?:about )?t = [-\d.]+ s)?"
    r"(?: \((?P<stat>.+?)\))?(?P<fault>, .+?)?: (?P<action>.*)$"
)
_AIDING = re.compile(
    r"^(?P<unit>GNSS receiver|Barometric altimeter)(?: (?P<serial>\S+))? "
    r"(?P<state>out of tolerance|glitching or degraded)(?P<when> from (?:about )?t = [-\d.]+ s)?"
    r"(?: \((?P<stat>.+?)\))?(?P<fault>, .+?)?: (?P<action>.*)$"
)
#: the estimated fault as the advisory names it (diagnostics.advisories._fault_words)
_FAULTS: list[tuple[re.Pattern[str], _Repl]] = [
    (re.compile(r"^, a bias step of (\S+) (\S+)(?: \((\d+) sigma\))?$"),
     lambda m: f", скачок смещения {m[1]} {_unit_ru(m[2])}" + (f" ({m[3]} σ)" if m[3] else "")),
    (re.compile(r"^, a bias drifting at (\S+) (\S+)$"),
     lambda m: f", дрейф смещения {m[1]} {_unit_ru(m[2])}"),
    (re.compile(r"^, its output stuck at (\S+) (\S+)$"),
     lambda m: f", выход застыл на {m[1]} {_unit_ru(m[2])}"),
    (re.compile(r"^, its noise (\S+) times the model's$"),
     r", шум в \1 раза выше модельного"),
    (re.compile(r"^, its velocity biased by (\S+) (\S+) \(position consistent with the INS\)$"),
     lambda m: f", смещение скорости {m[1]} {_unit_ru(m[2])} (координаты согласуются с БИНС)"),
    (re.compile(r"^, its position drifting at (\S+) (\S+) \(velocity consistent with the INS\)$"),
     lambda m: f", дрейф координат {m[1]} {_unit_ru(m[2])} (скорость согласуется с БИНС)"),
]  # fmt: skip
_UNITS_RU = {"m/s^2": "м/с²", "m/s^3": "м/с³", "m/s": "м/с", "rad/s": "рад/с",
             "rad/s^2": "рад/с²", "1": ""}  # fmt: skip
_SECOND = re.compile(r" A second fault, with (\w+) also failed\.$")


def _unit_ru(unit: str) -> str:
    return _UNITS_RU.get(unit, unit)


_WHEN = re.compile(r"^ from (?P<about>about )?t = (?P<t>[-\d.]+) s$")
_ACTIONS = {
    "replace the IMU or send it for repair; re-run calibration after replacement.": (
        "замените БИНС или отправьте её в ремонт; после замены повторите калибровку."
    ),
    "schedule a calibration check and watch its trend on the next flights.": (
        "запланируйте проверку калибровки и следите за трендом в следующих полётах."
    ),
    "inspect the antenna, cabling and receiver; its fixes were down-weighted while out of "
    "tolerance.": (
        "осмотрите антенну, кабели и приёмник; пока канал был вне допуска, его решения "
        "учитывались с пониженным весом."
    ),
    "check the antenna and RF environment; monitor on the next flights.": (
        "проверьте антенну и радиообстановку; наблюдайте в следующих полётах."
    ),
    "within the bias it can be calibrated for; recalibrate the IMU and watch its trend on the "
    "next flights.": (
        "в пределах смещения, которое устраняет калибровка; откалибруйте БИНС заново и следите "
        "за трендом в следующих полётах."
    ),
}
_AMBIGUOUS = " Isolation is ambiguous: verify with a bench test."
_AMBIGUOUS_RU = " Локализация неоднозначна: проверьте на стенде."

_REASONS: list[tuple[re.Pattern[str], str]] = [
    (re.compile(r"^no usable \(observable, non-failed\) samples$"),
     "нет пригодных отсчётов (наблюдаемых, до отказа)"),
    (re.compile(r"^too few usable samples \(M = (\d+) < (\d+)\)$"),
     r"слишком мало пригодных отсчётов (M = \1 < \2)"),
    (re.compile(r"^record shorter than 2 correlation times "
                r"\(T = (\S+) s < 2 x prior tau (\S+) s\)$"),
     r"запись короче двух времён корреляции (T = \1 с < 2 × априорное τ \2 с)"),
    (re.compile(r"^interval unbounded above \(long tau not excluded\)$"),
     "интервал не ограничен сверху (большое τ не исключено)"),
    (re.compile(r"^short record: T = (\S+) tau$"), r"короткая запись: T = \1 τ"),
    (re.compile(r"^poorly observable \(mean P_kk\|E > 0\.25 sigma_prior\^2\)$"),
     "плохо наблюдаемо (среднее P_kk|E > 0,25 σ²_апр)"),
    (re.compile(r"^maximum at the grid's longest tau (\S+) s$"),
     r"максимум на наибольшем τ сетки, \1 с"),
    (re.compile(r"^no estimate$"), "нет оценки"),
    (re.compile(r"^too few lags with valid products$"),
     "мало сдвигов с достаточным числом произведений"),
    (re.compile(r"^record is identically zero$"), "запись тождественно равна нулю"),
    (re.compile(r"^constant record \(no variation to identify\)$"),
     "постоянная запись (нечего идентифицировать)"),
    (re.compile(r"^estimate at the bound \(tau >= 10 x record\)$"),
     "оценка на границе (τ ≥ 10 × длительность записи)"),
    (re.compile(r"^estimate at the bound \(tau <= dt\)$"), "оценка на границе (τ ≤ dt)"),
]  # fmt: skip
_INSUFFICIENT: list[tuple[re.Pattern[str], str]] = [
    (re.compile(r"^record of (\S+) s is shorter than the (\S+) s F_S window: no sensor "
                r"statistic \((.*)\)$"),
     r"запись длиной \1 с короче окна F_S (\2 с): статистик датчиков нет (\3)"),
    (re.compile(r"^(\w+): no (\S+) s F_S window with enough testable epochs$"),
     r"\1: нет окна F_S длиной \2 с с достаточной долей проверяемых эпох"),
    (re.compile(r"^(\w+): (\d+) updates, fewer than the (\d+) \((\d+) windows of N = (\d+)\) "
                r"its failed rule needs$"),
     r"\1: обновлений \2, меньше \3 (\4 окна по N = \5), нужных правилу «неисправен»"),
]  # fmt: skip


#: the report's ``warnings`` (diagnostics.tolerances / diagnostics.profile write them)
_WARNING = re.compile(
    r"^tolerances \((?P<source>.+?)\) not calibrated for this flight: (?P<why>.*)$"
)
_SOURCES: list[tuple[re.Pattern[str], str]] = [
    (re.compile(r"^model$"), "модели"),
    (
        re.compile(r"^cached calibration of an earlier model (.+)$"),
        r"калибровка более ранней модели из кэша \1",
    ),
    (re.compile(r"^cached calibration (.+)$"), r"калибровка из кэша \1"),
    (re.compile(r"^packaged calibration for preset (.+)$"), r"поставляемая калибровка пресета \1"),
    (re.compile(r"^packaged mid-grade calibration$"), "поставляемая калибровка mid-grade"),
]
_DEPARTURES: list[tuple[re.Pattern[str], _Repl]] = [
    (re.compile(r"^GNSS at (\S+) Hz; tolerances calibrated at (\S+) Hz$"),
     r"ГНСС \1 Гц, а допуски откалиброваны при \2 Гц"),
    (re.compile(r"^IMU at (\S+) Hz; tolerances calibrated at (\S+) Hz$"),
     r"БИНС \1 Гц, а допуски откалиброваны при \2 Гц"),
    (re.compile(r"^a (\S+) flight; tolerances calibrated on (\S+) flights$"),
     lambda m: f"полёт класса «{_kind_ru(m[1])}», а допуски откалиброваны на полётах класса "
               f"«{_kind_ru(m[2])}»"),
    (re.compile(r"^the sensor model differs from the one the tolerances were calibrated for "
                r"\((\S+) vs (\S+): a tuned or edited model needs its own calibration\)$"),
     r"модель датчиков не та, для которой откалиброваны допуски (\1 и \2: настроенной "
     r"или изменённой модели нужна своя калибровка)"),
    (re.compile(r"^the tolerances do not record the sensor model they were calibrated for$"),
     "в допусках не записано, для какой модели датчиков они откалиброваны"),
    (re.compile(r"^the tolerances do not record the profile and model they were calibrated "
                r"for$"),
     "в допусках не записано, для какого профиля и модели они откалиброваны"),
]  # fmt: skip


_KINDS_RU = {
    "maneuvering": "манёвренный",
    "transport": "транспортный",
    "fast-jet": "скоростной реактивный",
    "fast_jet": "скоростной реактивный",
    "helicopter": "вертолётный",
}


def _kind_ru(kind: str) -> str:
    return _KINDS_RU.get(kind, kind)


#: the service's note on the calibration job a flight queued (calibrations.service)
_CALIBRATION_JOB = re.compile(
    r"^the calibration of model (?P<fp>\S+) for (?P<key>\S+) \(job (?P<job>\S+)\) "
    r"(?:is (?P<status>queued|running|succeeded); flights analysed after it has succeeded are "
    r"judged under it|failed: (?P<error>.*); an admin can retry it on the jobs page|"
    r"(?P<gone>succeeded) but its block is not in this worker's calibration cache \(every "
    r"worker must share NAVHEALTH_DATA_DIR\); an admin can retry it on the jobs page)$"
)
_JOB_STATUS_RU = {"queued": "в очереди", "running": "выполняется", "succeeded": "выполнена"}


def _calibration_job_ru(m: re.Match[str]) -> str:
    what = f"калибровка модели {m['fp']} для профиля {m['key']} (задача {m['job']})"
    if m["gone"]:
        return (
            f"{what} выполнена, но её блока нет в кэше калибровок этого обработчика (все "
            "обработчики должны видеть общий NAVHEALTH_DATA_DIR); администратор может повторить её"
            " на странице задач"
        )
    if m["status"]:
        return (
            f"{what}: {_JOB_STATUS_RU[m['status']]}; полёты, проанализированные после её "
            "завершения, оцениваются по ней"
        )
    return f"{what} не удалась: {m['error']}; администратор может повторить её на странице задач"


def warning_text(text: str, lang: str) -> str:
    """One of the report's ``warnings`` in ``lang`` (unknown forms shown as written)."""
    if lang != "ru":
        return text
    job = _CALIBRATION_JOB.match(text)
    if job is not None:
        return _calibration_job_ru(job)
    m = _WARNING.match(text)
    if m is None:
        return text
    source = _by_patterns(m["source"], _SOURCES) or m["source"]
    why = _by_patterns(m["why"], _DEPARTURES) or m["why"]
    return f"допуски ({source}) откалиброваны не для этого полёта: {why}"


def _by_patterns(text: str, table: list[tuple[re.Pattern[str], _Repl]]) -> str | None:
    for pattern, repl in table:
        if pattern.match(text):
            return pattern.sub(repl, text)
    return None


def identification_reason(text: str | None, lang: str) -> str | None:
    """The reason an identification gave (``"; "``-joined parts) in ``lang``."""
    if not text or lang != "ru":
        return text
    parts = []
    for part in text.split("; "):
        inner = part[len("not identified: ") :] if part.startswith("not identified: ") else None
        if inner is not None:
            got = identification_reason(inner, lang)
            parts.append(f"не идентифицировано: {got}")
            continue
        parts.append(_by_patterns(part, _REASONS) or part)
    return "; ".join(parts)


def insufficient_reason(text: str, lang: str) -> str:
    """One of the report's ``insufficient_data_reasons`` in ``lang``."""
    if lang != "ru":
        return text
    return _by_patterns(text, _INSUFFICIENT) or text


def _when_ru(when: str | None) -> str:
    if not when:
        return ""
    m = _WHEN.match(when)
    if m is None:
        return when
    return f" примерно с t = {m['t']} с" if m["about"] else f" с t = {m['t']} с"


def advisory_text(text: str, lang: str, state: Callable[[str | None], str]) -> str:
    """An advisory of the report in ``lang`` (its numbers, serials and statistic kept).

    ``state`` names a state in ``lang`` (the sensor's verdict is named as on the badges).
    """
    if lang != "ru":
        return text
    amb = text.endswith(_AMBIGUOUS)
    core = text[: -len(_AMBIGUOUS)] if amb else text
    second = _SECOND.search(core)
    if second is not None:
        core = core[: second.start()]
    second_ru = f" Второй отказ: {second[1]} также неисправен." if second else ""
    fault_ru = ""
    m = _ADVISORY.match(core) or _AIDING.match(core)
    if m is not None and m["fault"]:
        fault_ru = _by_patterns(m["fault"], _FAULTS) or ""
        if not fault_ru:  # a fault form not known here: the advisory stays as written
            return text
    m = _ADVISORY.match(core)
    if m is not None and m["action"] in _ACTIONS:
        serial = f" БИНС {m['serial']}" if m["serial"] else ""
        stat = f" ({m['stat']})" if m["stat"] else ""
        return (
            f"{_AXIS_RU[m['word']]} {m['axis']}{serial}: {state(m['state'])}"
            f"{_when_ru(m['when'])}{stat}{fault_ru}. {_capital(_ACTIONS[m['action']])}"
            + second_ru
            + (_AMBIGUOUS_RU if amb else "")
        )
    m = _AIDING.match(core)
    if m is not None and m["action"] in _ACTIONS and not amb:
        unit = "Приёмник GNSS" if m["unit"] == "GNSS receiver" else "Барометрический высотомер"
        serial = f" {m['serial']}" if m["serial"] else ""
        what = "вне допуска" if m["state"] == "out of tolerance" else "выбросы или ухудшение"
        stat = f" ({m['stat']})" if m["stat"] else ""
        return (
            f"{unit}{serial}: {what}{_when_ru(m['when'])}{stat}{fault_ru}. "
            f"{_capital(_ACTIONS[m['action']])}"
        )
    return text


def _capital(s: str) -> str:
    return s[:1].upper() + s[1:]


def _number(x: float | None) -> str:
    return "—" if x is None else f"{x:.4g}"


def model_updated_text(data: dict[str, Any], t: Callable[..., str]) -> str:
    """A ``model updated`` advisory (:mod:`navhealth.fleet.model_advisory`) in the page's
    language, from its data rather than its English text."""
    lo, hi = (data.get("tau_ci_s") or [None, None])[:2]
    return t(
        "adv_model_updated",
        sensor=data.get("sensor"),
        serial=data.get("unit_serial"),
        version=data.get("version"),
        tau_from=_number(data.get("tau_from_s")),
        tau_to=_number(data.get("tau_to_s")),
        lo=_number(lo),
        hi=_number(hi),
        n=data.get("n_flights"),
    )
