"""The dashboard in a real headless Chromium: sign-in, fleet, aircraft trends, flight
figures, upload to ``succeeded``, viewer restrictions, Russian, nothing leaves 127.0.0.1.
Screenshots of each page are saved in the test's output folder (tmp dir, ``screens/``)."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

SHOTS_ENV = "NAVHEALTH_E2E_SCREENSHOTS"  # also copy the screenshots there (README figures)


@pytest.fixture(scope="module")
def shots(server):
    d = Path(server["tmp"]) / "screens"
    d.mkdir(exist_ok=True)
    yield d
    if os.environ.get(SHOTS_ENV):
        out = Path(os.environ[SHOTS_ENV])
        out.mkdir(parents=True, exist_ok=True)
        for p in d.glob("*.png"):
            shutil.copy(p, out / f"dashboard-{p.name}")


def _login(page, base, user):
    page.goto(f"{base}/login")
    page.fill("input[name=username]", user)
    page.fill("input[name=password]", "dashboard-pw-1")
    page.click("button[type=submit]")
    page.wait_for_url(f"{base}/")


def _plot_info(page, selector):
    return page.evaluate(
        """sel => Array.from(document.querySelectorAll(sel)).filter(e => e.data).map(e => ({
            traces: e.data.length,
            svg: !!e.querySelector('svg.main-svg'),
            shapes: e.querySelectorAll('.shapelayer path').length,
            points: e.querySelectorAll('.scatterlayer .point').length}))""",
        selector,
    )


def test_engineer_journey(page, server, shots):
    base = server["base"]
    _login(page, base, "e2e-engineer")
    rows = page.locator("#fleet-table tbody tr")
    assert rows.count() == 3
    bad = page.locator("tr[data-tail=E2E-BAD]")
    assert "failed" in bad.inner_text()  # state in words, not colour alone
    assert "serviceable" in page.locator("tr[data-tail=E2E-OK]").inner_text()
    assert page.locator("svg.glyph polyline").count() == 3
    page.screenshot(path=str(shots / "fleet.png"), full_page=True)

    page.click("a[href='/aircraft/E2E-BAD']")
    page.wait_for_selector("#sensor-accel_x .fig svg.main-svg")
    plots = _plot_info(page, "#sensor-accel_x .fig")
    assert len(plots) == 5 and all(p["svg"] and p["traces"] >= 1 for p in plots)
    assert plots[0]["traces"] >= 2 and plots[1]["traces"] >= 2  # F_S max, beta_S max
    assert plots[0]["shapes"] >= 2  # F_S max: the degraded and failed tolerance lines
    assert plots[0]["points"] >= 3
    assert page.locator("text=Acknowledge").count() >= 1
    page.screenshot(path=str(shots / "aircraft.png"), full_page=False)

    page.locator("#flights-table a").first.click()
    page.wait_for_selector("#fig-sensor-accel_x svg.main-svg")
    # sections closed at load (sensors and channels in tolerance, correlation functions) draw
    # their figures when opened
    closed = page.locator("details.figs:not([open]) .fig")
    assert closed.count() >= 1 and not closed.first.evaluate("e => !!e.data")
    page.eval_on_selector_all("details.figs", "ds => ds.forEach(d => { d.open = true; })")
    page.wait_for_selector("[id^=fig-acf-] svg.main-svg")
    for sel in ("#fig-sensor-accel_x .fig", "[id^=fig-channel-] .fig", "[id^=fig-acf-] .fig"):
        info = _plot_info(page, sel)
        assert info and all(p["svg"] and p["traces"] >= 1 for p in info), sel
    assert page.locator("table.decisions tbody tr").count() >= 12
    page.screenshot(path=str(shots / "flight.png"), full_page=False)
    page.emulate_media(media="print")
    page.screenshot(path=str(shots / "flight-print.png"), full_page=False)
    page.emulate_media(media="screen")

    page.goto(f"{base}/upload")
    page.set_input_files("#file-input", str(server["upload"]))
    link = page.locator("li.upload.ok a.result")
    link.wait_for(timeout=150_000)
    assert page.locator("li.upload").get_attribute("data-status") == "succeeded"
    assert page.locator("li.upload progress.upload").evaluate("e => e.value") == 1
    page.screenshot(path=str(shots / "upload.png"), full_page=False)
    link.click()
    page.wait_for_selector("h1:has-text('E2E-NEW')")

    page.goto(f"{base}/jobs")
    assert page.locator(".jobstate-succeeded").count() >= 6
    page.screenshot(path=str(shots / "jobs.png"), full_page=False)
    assert not [e for e in page.errors if "Content Security Policy" in e], page.errors


def test_rejected_upload_shows_problems(page, server):
    base = server["base"]
    _login(page, base, "e2e-engineer")
    page.goto(f"{base}/upload")
    bad = Path(server["tmp"]) / "broken.zip"
    bad.write_bytes(b"PK\x03\x04 this is not a flight log")
    page.set_input_files("#file-input", str(bad))
    item = page.locator("li.upload.bad")
    item.wait_for(timeout=30_000)
    assert "rejected (422)" in item.inner_text()
    assert page.locator("li.upload.bad ul.problems li").count() >= 1
    page.reload()
    assert "broken.zip" in page.locator("#history").inner_text()


def test_viewer_cannot_acknowledge_and_russian_works(page, server, shots):
    base = server["base"]
    _login(page, base, "e2e-viewer")
    page.goto(f"{base}/aircraft/E2E-BAD")
    assert page.locator("button:has-text('Acknowledge')").count() == 0
    status = page.evaluate(
        """async () => {
            const token = document.querySelector('input[name=csrf_token]').value;
            const body = new URLSearchParams({csrf_token: token, kind: 'acknowledge'});
            const r = await fetch('/aircraft/E2E-BAD/advisories/adv_000', {method: 'POST', body});
            return r.status; }"""
    )
    assert status == 403
    page.click("#lang-switch")
    page.wait_for_selector("text=Тренды по полётам")
    text = page.inner_text("body")
    assert "неисправен" in text and "Прогноз" in text
    page.wait_for_selector("#sensor-accel_x .modebar-btn", state="attached")
    titles = page.eval_on_selector_all(
        "#sensor-accel_x .modebar-btn[data-title]", "bs => bs.map(b => b.dataset.title)"
    )
    assert titles and all(re.search("[а-яА-Я]", t) for t in titles), titles  # plotly's too
    page.goto(f"{base}/")
    assert "Парк" in page.inner_text("h1")
    assert "исправен" in page.locator("tr[data-tail=E2E-OK]").inner_text()
    page.screenshot(path=str(shots / "fleet-ru.png"), full_page=True)
    # no English word a user reads, on the real server's pages (tests/dashboard/test_russian)
    from dashboard.test_russian import english_words

    flight = page.locator("#fleet-table tr[data-tail=E2E-BAD] td a").nth(1).get_attribute("href")
    for url in ("/", "/aircraft/E2E-BAD", flight, "/upload", "/jobs"):
        r = page.request.get(f"{base}{url}")
        assert r.status == 200 and english_words(r.text()) == [], (url, english_words(r.text()))
    page.click("#lang-switch")


def test_fleet_sorted_worst_first_counting_every_open_advisory(page, server):
    base = server["base"]
    _login(page, base, "e2e-viewer")
    order = page.eval_on_selector_all(
        "#fleet-table tbody tr", "rows => rows.map(r => r.dataset.tail)"
    )
    # failed first, although E2E-AOK comes first by name
    assert order.index("E2E-BAD") < order.index("E2E-AOK")
    assert order[0] == "E2E-BAD"
    bad = page.locator("tr[data-tail=E2E-BAD]")
    shown = int(bad.locator("td").nth(3).inner_text())
    due = bad.locator("td.due").inner_text()
    assert "beyond failed (accel_x)" in due or "h to" in due
    page.goto(f"{base}/aircraft/E2E-BAD")
    open_rows = page.locator("table.advisories tbody tr.open")
    flights = open_rows.locator("td:first-child a").all_inner_texts()
    # every unacknowledged advisory of the tail, not only the latest flight's
    assert shown == open_rows.count() and len(set(flights)) >= 2, (shown, flights)


@pytest.mark.parametrize(("path", "ready"), [
    ("/docs", ".swagger-ui .opblock"),
    ("/redoc", "[data-section-id], .api-content"),
])  # fmt: skip
def test_api_docs_render_offline(page, server, path, ready):
    """Swagger UI and ReDoc render with nothing fetched beyond 127.0.0.1 (the page fixture
    aborts and reports any other request)."""
    page.goto(f"{server['base']}{path}")
    page.wait_for_selector(ready, timeout=30_000)
    assert "NavHealth" in page.inner_text("body")
    outside = [u for u in page.seen if not u.startswith((server["base"] + "/", "data:"))]
    assert not outside, outside
    assert any("/static/api-docs/" in u for u in page.seen)


def test_several_files_at_once_each_with_its_own_progress(page, server, shots):
    """Three files chosen at once (two small logs and an empty file): one request each, the
    jobs' progress over one event stream, two done with a link, one said to be empty; then,
    without EventSource, the same page falls back to polling."""
    from dashboard.helpers import flight_zip

    base, tmp = server["base"], Path(server["tmp"])
    paths = [tmp / "multi-1.zip", tmp / "multi-2.zip", tmp / "multi-empty.zip"]
    paths[0].write_bytes(flight_zip(310, tail="E2E-MULTI", day=1))
    paths[1].write_bytes(flight_zip(311, tail="E2E-MULTI", day=2))
    paths[2].write_bytes(b"")
    _login(page, base, "e2e-engineer")
    page.goto(f"{base}/upload")
    page.set_input_files("#file-input", [str(p) for p in paths])
    items = page.locator("li.upload")
    assert items.count() == 3
    page.wait_for_function(
        "() => Array.from(document.querySelectorAll('li.upload'))"
        ".every(li => ['done', 'failed', 'rejected'].includes(li.dataset.state))",
        timeout=120_000,
    )
    states = {
        items.nth(i).locator(".name").inner_text().split(" (")[0]: items.nth(i) for i in range(3)
    }
    for name in ("multi-1.zip", "multi-2.zip"):
        item = states[name]
        assert item.get_attribute("data-state") == "done", item.inner_text()
        assert item.locator("progress.job").evaluate("e => e.value") == 1
        assert item.locator("a.result").get_attribute("href").startswith("/flights/fl_")
    empty = states["multi-empty.zip"]
    assert empty.get_attribute("data-state") == "rejected"
    assert "empty file" in empty.inner_text() and "unrecognised" not in empty.inner_text()
    assert empty.get_attribute("data-reason") == "empty_file"
    # one POST per file; progress over the event stream, not by polling
    assert sum("/upload/file" in u for u in page.seen) == 3
    assert any("/api/v1/jobs/events?id=" in u for u in page.seen)
    assert not any(re.search(r"/jobs/job_\w+/status", u) for u in page.seen)
    page.screenshot(path=str(shots / "upload-multi.png"), full_page=False)
    page.reload()
    history = page.locator("#history").inner_text()
    assert all(p.name in history for p in paths) and "empty file" in history

    # no EventSource in this browser: the page polls the job instead (a known file: its job
    # has finished, so the poll ends at once)
    page.add_init_script("delete window.EventSource")
    page.goto(f"{base}/upload")
    assert page.evaluate("typeof window.EventSource") == "undefined"
    page.set_input_files("#file-input", str(paths[0]))
    page.locator("li.upload[data-state=done] a.result").wait_for(timeout=30_000)
    assert any(re.search(r"/jobs/job_\w+/status", u) for u in page.seen)
