"""Dashboard strings in English and Russian (the method's home); state names of DESIGN §3.

``translator(lang)`` returns ``t(key, **fmt)``; an unknown key falls back to English and then
to the key itself, so a missing translation shows up as readable text, never as an error
(the dashboard tests fail on any English left on a Russian page). A string may be a tuple of
plural forms, chosen by the ``n`` argument with the language's rule (:func:`plural_form`):
``t("n_flights", n=5)`` is "5 полётов". The catalogs are :mod:`.strings_en` and
:mod:`.strings_ru`.
"""

from __future__ import annotations

from collections.abc import Callable

from .strings_en import EN
from .strings_ru import RU

LANGS = ("en", "ru")
DEFAULT_LANG = "en"

STATES = {
    "en": {"serviceable": "serviceable", "degraded": "degraded", "failed": "failed"},
    "ru": {"serviceable": "исправен", "degraded": "работоспособен", "failed": "неисправен"},
}

STRINGS = {"en": EN, "ru": RU}

__all__ = [
    "DEFAULT_LANG",
    "LANGS",
    "STRINGS",
    "normalize_lang",
    "plural_form",
    "state_name",
    "translator",
    "word",
]


def normalize_lang(lang: str | None) -> str:
    """``lang`` if supported, else the default (English)."""
    return lang if lang in LANGS else DEFAULT_LANG


def plural_form(lang: str, n: int) -> int:
    """Index of the plural form of ``n`` in ``lang``'s tuple of forms.

    English ``(one, other)``: 1 -> one. Russian ``(one, few, many)`` (CLDR): n % 10 == 1 and
    n % 100 != 11 -> one (1, 21, 101 полёт); n % 10 in 2..4 and n % 100 not in 12..14 -> few
    (2, 3, 24 полёта); else many (5, 11, 12, 15, 100 полётов).
    """
    n = abs(int(n))
    if normalize_lang(lang) == "ru":
        if n % 10 == 1 and n % 100 != 11:
            return 0
        if 2 <= n % 10 <= 4 and not 12 <= n % 100 <= 14:
            return 1
        return 2
    return 0 if n == 1 else 1


def state_name(lang: str, state: str | None) -> str:
    """The state's name in ``lang`` (``неисправен`` for ``failed`` in Russian)."""
    if state is None:
        return "—"
    return STATES[normalize_lang(lang)].get(state, state)


def word(lang: str, prefix: str, value: str | None) -> str:
    """The word for a stored value (a status, a stage, a role): the string ``prefix + value``
    in ``lang``, else in English, else the value itself (a value this version does not know)."""
    if value is None:
        return "—"
    key = f"{prefix}{value}"
    text = STRINGS[normalize_lang(lang)].get(key) or EN.get(key)
    return text if isinstance(text, str) else str(value)


def translator(lang: str) -> Callable[..., str]:
    """``t(key, **fmt)`` for ``lang``: the string, formatted; English, then the key, as fallback.

    A tuple of plural forms needs ``n`` among ``fmt``.
    """
    lang = normalize_lang(lang)
    table = STRINGS[lang]

    def t(key: str, **fmt: object) -> str:
        text = table.get(key)
        used = lang
        if not text:
            text, used = EN.get(key) or key, "en"
        if isinstance(text, tuple):
            n = fmt.get("n")
            if not isinstance(n, int):
                raise TypeError(f"string {key!r} has plural forms: pass an integer n")
            forms = text
            text = forms[min(plural_form(used, n), len(forms) - 1)]
        return text.format(**fmt) if fmt else text

    return t
