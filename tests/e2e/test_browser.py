"""The dashboard in a real headless Chromium: sign-in, fleet, aircraft trends, flight
figures, upload to ``succeeded``, viewer restrictions, Russian, nothing leaves 127.0.0.1.
Screenshots of each page are saved in the test's output folder (tmp dir, ``screens/``)."""

from __future__ import annotations

import os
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
    assert rows.count() == 2
    bad = page.locator("tr[data-tail=E2E-BAD]")
    assert "failed" in bad.inner_text()  # state in words, not colour alone
    assert "serviceable" in page.locator("tr[data-tail=E2E-OK]").inner_text()
    assert page.locator("svg.glyph polyline").count() == 2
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
    page.goto(f"{base}/")
    assert "Парк" in page.inner_text("h1")
    assert "исправен" in page.locator("tr[data-tail=E2E-OK]").inner_text()
    page.screenshot(path=str(shots / "fleet-ru.png"), full_page=True)
    page.click("#lang-switch")
