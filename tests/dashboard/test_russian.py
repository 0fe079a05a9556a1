"""Every page in Russian has no English word a user sees: the visible text, the attributes a
user reads (placeholder, title, labels), the upload page's script words and the figures'
titles, axes, legends, annotations and hover texts are checked against an allow-list of
non-words (tail numbers, flight, job and unit ids, sensor names, units, symbols, acronyms).

Left out on purpose, as data rather than the dashboard's words: a failed job's error text and
an upload's rejection detail and problems (messages of the service and the log validator,
classes ``err``, ``detail``, ``problems``), what users typed (usernames, API key names,
aircraft types: class ``userdata``), and the language switch, which names English in
English. Plurals follow the Russian rule (1 полёт, 2 полёта, 5 полётов, 11 полётов, 21 полёт).
"""

from __future__ import annotations

import html
import json
import re
from html.parser import HTMLParser

import pytest

from navhealth.dashboard.i18n import EN, RU, plural_form, translator

from .conftest import TAIL
from .helpers import login

#: words of Latin letters that are not English to a Russian reader: names, acronyms, units
ALLOWED = {
    "NavHealth",
    "GNSS",
    "CSV",
    "JSON",
    "UTC",
    "CUSUM",
    "API",
    "Language",  # the switch to English is in English
    "English",
    "gnss",  # the aiding units' ids, as the report names them
    "baro",
}
SKIP_CLASSES = {"err", "detail", "problems", "lang", "userdata"}
READ_ATTRS = ("placeholder", "title", "aria-label", "alt")
WORD = re.compile(r"(?<!\w)[A-Za-z][A-Za-z0-9_\-.'/]*")


class _Visible(HTMLParser):
    """Visible text and read attributes, outside <script>/<style> and the skipped classes."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[tuple[str, bool]] = []
        self.out: list[str] = []
        self.figures: list[dict] = []

    def _skipping(self) -> bool:
        return any(skip for _, skip in self.stack)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        classes = set((a.get("class") or "").split())
        skip = tag in ("script", "style", "code") or bool(classes & SKIP_CLASSES)
        void = tag in ("input", "meta", "link", "br", "img", "hr")
        if not self._skipping() and not skip:
            self.out += [a[k] for k in READ_ATTRS if a.get(k)]
            self.out += [v for k, v in a.items() if k.startswith("data-t-") and k != "data-t-words"]
            if a.get("data-t-words"):
                self.out += list(json.loads(a["data-t-words"]).values())
            if tag == "input" and a.get("type") in ("submit", "button") and a.get("value"):
                self.out.append(a["value"])
        if a.get("data-figure"):
            self.figures.append(json.loads(a["data-figure"]))
        if not void:
            self.stack.append((tag, skip))

    def handle_endtag(self, tag):
        while self.stack:
            t, _ = self.stack.pop()
            if t == tag:
                break

    def handle_data(self, data):
        if not self._skipping():
            self.out.append(data)


def _figure_texts(fig: dict) -> list[str]:
    layout = fig.get("layout") or {}
    texts = [(layout.get("title") or {}).get("text", "")]
    for axis in ("xaxis", "yaxis"):
        texts.append(((layout.get(axis) or {}).get("title") or {}).get("text", ""))
    texts += [a.get("text", "") for a in layout.get("annotations") or []]
    for tr in fig.get("data") or []:
        if tr.get("showlegend") is not False:
            texts.append(tr.get("name", ""))
        texts += [t for t in tr.get("text") or [] if isinstance(t, str)]
        hover = re.sub(r"%\{[^}]*\}|<[^>]*>", " ", tr.get("hovertemplate", ""))
        texts.append(hover)
    return texts


def english_words(page: str) -> list[str]:
    """The words of Latin letters in what a user reads on ``page`` that are not allowed."""
    p = _Visible()
    p.feed(page)
    texts = p.out + [t for f in p.figures for t in _figure_texts(f)]
    bad = []
    for text in texts:
        for w in WORD.findall(html.unescape(text)):
            w = w.rstrip(".'/")
            # ids, tails, serials, sensor and channel names carry digits, "_" or "-"
            if len(w) <= 1 or re.search(r"[\d_\-]", w) or w in ALLOWED:
                continue
            bad.append(w)
    return bad


def _pages(fleet) -> list[str]:
    return [
        "/",
        f"/aircraft/{TAIL}",
        *[f"/flights/{f}" for f in fleet["flights"]],
        "/upload",
        "/jobs",
        "/jobs?status=failed",
        "/admin",
        "/aircraft/NO-SUCH-TAIL",
    ]


def test_every_page_in_russian_has_no_english_word(fleet):
    c = fleet["client"]
    login(c, "d-admin")
    c.cookies.set("navhealth_lang", "ru")
    try:
        found = {}
        for url in _pages(fleet):
            r = c.get(url)
            assert r.status_code in (200, 404), url
            words = english_words(r.text)
            if words:
                found[url] = sorted(set(words))
        c.cookies.clear()
        c.cookies.set("navhealth_lang", "ru")
        words = english_words(c.get("/login").text)
        if words:
            found["/login"] = sorted(set(words))
    finally:
        c.cookies.set("navhealth_lang", "en")
    assert not found, found


def test_the_check_catches_english():
    page = (
        '<p>Парк <span class="err">Traceback</span></p>'
        '<input placeholder="Filter…"><div data-figure="{&quot;data&quot;: [], &quot;layout'
        '&quot;: {&quot;title&quot;: {&quot;text&quot;: &quot;accel_x: F_S max&quot;}}}"></div>'
    )
    assert english_words(page) == ["Filter", "max"]
    assert english_words("<p>DASH-1-0004 · accel_x · GNSS · 13 с</p>") == []


def test_every_english_string_has_russian():
    missing = sorted(k for k in EN if k not in RU and k not in ("app",))
    assert not missing, missing
    for key, en in EN.items():  # plural strings are plural in both
        if key in RU:
            assert isinstance(RU[key], tuple) == isinstance(en, tuple), key
            if isinstance(en, tuple):
                assert len(en) == 2 and len(RU[key]) == 3, key


@pytest.mark.parametrize(
    ("n", "text"),
    [
        (1, "1 полёт"),
        (2, "2 полёта"),
        (4, "4 полёта"),
        (5, "5 полётов"),
        (11, "11 полётов"),
        (12, "12 полётов"),
        (14, "14 полётов"),
        (15, "15 полётов"),
        (21, "21 полёт"),
        (22, "22 полёта"),
        (25, "25 полётов"),
        (101, "101 полёт"),
        (111, "111 полётов"),
        (0, "0 полётов"),
    ],
)
def test_russian_plurals(n, text):
    assert translator("ru")("n_flights", n=n) == text


def test_english_plurals_and_the_rule():
    t = translator("en")
    assert t("n_flights", n=1) == "1 flight" and t("n_flights", n=15) == "15 flights"
    assert [plural_form("ru", n) for n in (1, 3, 7, 11, 13, 21, 23, 27)] == [0, 1, 2, 2, 2, 0, 1, 2]
    with pytest.raises(TypeError):
        t("n_flights")


def test_a_failed_job_is_not_called_a_failed_sensor():
    t = translator("ru")
    assert t("status_failed") != "неисправен"
    assert "неисправ" not in t("status_failed")
