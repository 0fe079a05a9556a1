"""Pages over a real app and database: every page renders for each role, security headers,
CSRF and roles on posts, another organisation's objects answer 404, downloads and CSV."""

from __future__ import annotations

import csv
import io
import json
import re

import pytest

from .conftest import OTHER_TAIL, TAIL
from .helpers import login

ROLES = ("d-viewer", "d-engineer", "d-admin")


def _figures(html: str) -> list[dict]:
    import html as h

    return [json.loads(h.unescape(m)) for m in re.findall(r'data-figure="([^"]*)"', html)]


def test_pages_require_sign_in(fleet):
    c = fleet["client"]
    c.cookies.clear()
    for url in ("/", f"/aircraft/{TAIL}", f"/flights/{fleet['flights'][0]}", "/upload", "/jobs"):
        r = c.get(url, follow_redirects=False)
        assert r.status_code == 303 and r.headers["location"].startswith("/login?next="), url


def test_api_key_does_not_open_pages(fleet):
    c = fleet["client"]
    c.cookies.clear()
    r = c.get("/", headers={"Authorization": f"Bearer {fleet['key_a']}"}, follow_redirects=False)
    assert r.status_code == 303


def test_wrong_password_and_login_csrf(fleet):
    c = fleet["client"]
    c.cookies.clear()
    r = c.get("/login")
    token = re.search(r'name="csrf_token" value="([^"]+)"', r.text).group(1)
    r = c.post("/login", data={"username": "d-viewer", "password": "nope", "csrf_token": token})
    assert r.status_code == 401 and "Wrong username or password" in r.text
    r = c.post("/login", data={"username": "d-viewer", "password": "dashboard-pw-1"})
    assert r.status_code == 403  # no login CSRF token


@pytest.mark.parametrize("user", ROLES)
def test_every_page_renders_for_each_role(fleet, user):
    c = fleet["client"]
    login(c, user)
    fl = fleet["flights"]
    r = c.get("/")
    assert r.status_code == 200 and TAIL in r.text and OTHER_TAIL not in r.text
    # the condition is shown in words as well as colour
    assert re.search(r'state-(serviceable|degraded|failed)"><span class="dot"', r.text)
    assert "failed" in r.text  # the tail's latest flight has a 30 sigma accelerometer step
    r = c.get(f"/aircraft/{TAIL}")
    assert r.status_code == 200
    figs = _figures(r.text)
    assert len(figs) >= 6 * 5
    r = c.get(f"/flights/{fl[-1]}")
    assert r.status_code == 200 and "Decision table" in r.text
    kinds = {f["layout"]["title"]["text"].split(": ")[1].split(" (")[0] for f in _figures(r.text)}
    assert {"error estimate", "backward statistics", "forward statistics"} <= kinds
    assert "correlation function" in kinds
    assert c.get("/upload").status_code == 200
    assert c.get("/jobs").status_code == 200
    r = c.get("/admin")
    assert r.status_code == (200 if user == "d-admin" else 403)
    has_ack = "Acknowledge</button>" in c.get(f"/aircraft/{TAIL}").text
    assert has_ack == (user != "d-viewer")


def test_security_headers(fleet):
    c = fleet["client"]
    login(c, "d-viewer")
    for url in ("/", f"/aircraft/{TAIL}", "/login"):
        h = c.get(url).headers
        csp = h["content-security-policy"]
        script = next(d for d in csp.split(";") if d.strip().startswith("script-src"))
        assert "unsafe-inline" not in script and "unsafe-eval" not in script
        assert "frame-ancestors 'none'" in csp
        assert h["x-content-type-options"] == "nosniff"
    r = c.get("/")
    assert "<script>" not in r.text and "onclick" not in r.text  # no inline scripts at all


def test_plotly_served_locally(fleet):
    r = fleet["client"].get("/static/vendor/plotly.min.js")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/javascript")
    assert len(r.content) > 1_000_000
    assert fleet["client"].get("/static/../../pyproject.toml").status_code == 404


def _advisory_ids(html: str) -> list[str]:
    return re.findall(r"/advisories/(adv_[0-9a-f]+)", html)


def test_other_org_answers_404(fleet):
    c = fleet["client"]
    login(c, "d-admin")
    assert c.get(f"/aircraft/{OTHER_TAIL}").status_code == 404
    assert c.get(f"/flights/{fleet['other_flight']}").status_code == 404
    assert c.get(f"/flights/{fleet['other_flight']}/log").status_code == 404
    assert c.get(f"/flights/{fleet['other_flight']}/report.json").status_code == 404
    r = c.get(f"/aircraft/{OTHER_TAIL}/trends.csv?subject=accel_x&metric=F_S_max")
    assert r.status_code == 404


def test_viewer_cannot_act_and_csrf_is_required(fleet):
    c = fleet["client"]
    token = login(c, "d-engineer")
    adv = _advisory_ids(c.get(f"/aircraft/{TAIL}").text)
    assert adv, "the faulty flight raised an advisory"
    url = f"/aircraft/{TAIL}/advisories/{adv[0]}"
    assert c.post(url, data={"kind": "acknowledge"}).status_code == 403  # no CSRF token
    r = c.post(url, data={"kind": "acknowledge", "csrf_token": "x" * 64})
    assert r.status_code == 403
    vtoken = login(c, "d-viewer")
    r = c.post(url, data={"kind": "acknowledge", "csrf_token": vtoken})
    assert r.status_code == 403
    token = login(c, "d-engineer")
    r = c.post(url, data={"kind": "acknowledge", "csrf_token": token}, follow_redirects=False)
    assert r.status_code == 303
    assert "acknowledged — d-engineer" in c.get(f"/aircraft/{TAIL}").text
    # another organisation's engineer cannot act on it: 404
    login(c, "b-engineer")
    btoken = login(c, "b-engineer")
    r = c.post(url, data={"kind": "acknowledge", "csrf_token": btoken})
    assert r.status_code == 404


def test_replacement_resets_trend_segment_and_hours(fleet):
    c = fleet["client"]
    token = login(c, "d-engineer")
    before = c.get("/").text
    adv = _advisory_ids(c.get(f"/aircraft/{TAIL}").text)
    r = c.post(
        f"/aircraft/{TAIL}/advisories/{adv[-1]}",
        data={
            "kind": "maintenance",
            "note": "IMU swapped",
            "new_serial": "IMU-D-2",
            "csrf_token": token,
        },
        follow_redirects=False,
    )
    assert r.status_code == 303
    page = c.get(f"/aircraft/{TAIL}").text
    assert "IMU-D-2" in page and "IMU replaced, new serial IMU-D-2" in page
    # every flight was before the replacement: the current segment is empty -> insufficient
    # data, with that reason, for each sensor's F_S and bias prognoses
    assert page.count("insufficient data: no flight in the current segment") >= 12
    after = c.get("/").text
    hours = re.search(r'data-tail="DASH-1">.*?class="hours" data-value="([0-9.]+)"', after, re.S)
    assert before != after and hours is not None and float(hours.group(1)) == 0.0


def test_downloads_and_csv(fleet):
    c = fleet["client"]
    login(c, "d-viewer")
    fid = fleet["flights"][-1]
    r = c.get(f"/flights/{fid}/report.json")
    assert r.status_code == 200 and r.json()["schema"] == "navhealth.report/1"
    r = c.get(f"/flights/{fid}/log")
    assert r.status_code == 200 and r.content[:2] == b"PK"
    r = c.get(f"/aircraft/{TAIL}/trends.csv?subject=accel_x&metric=F_S_max")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert len(rows) == 4 and all(float(x["value"]) > 0 for x in rows)
    api = c.get(f"/api/v1/aircraft/{TAIL}/trends?sensor=accel_x&metric=F_S_max").json()
    assert [float(x["value"]) for x in rows] == [p["value"] for p in api["points"]]


def test_language_switch(fleet):
    c = fleet["client"]
    login(c, "d-viewer")
    r = c.get("/lang/ru?next=/", follow_redirects=True)
    assert "Парк" in r.text and ("неисправен" in r.text or "исправен" in r.text)
    r = c.get("/lang/en?next=//evil.example", follow_redirects=False)
    assert r.headers["location"] == "/"
    c.cookies.set("navhealth_lang", "en")


def test_upload_page_rejects_with_problems_and_records_history(fleet):
    c = fleet["client"]
    token = login(c, "d-engineer")
    files = {"file": ("bad.zip", io.BytesIO(b"not a flight log"), "application/zip")}
    r = c.post("/upload/file", files=files, headers={"X-File-Name": "bad.zip"})
    assert r.status_code == 403  # no CSRF header
    files = {"file": ("bad.zip", io.BytesIO(b"not a flight log"), "application/zip")}
    r = c.post(
        "/upload/file", files=files, headers={"X-File-Name": "bad.zip", "X-CSRF-Token": token}
    )
    assert r.status_code == 422 and r.json()["problems"]
    page = c.get("/upload").text
    assert "bad.zip" in page and "rejected" in page
    vtoken = login(c, "d-viewer")
    files = {"file": ("bad.zip", io.BytesIO(b"x"), "application/zip")}
    r = c.post("/upload/file", files=files, headers={"X-CSRF-Token": vtoken})
    assert r.status_code == 403


def test_upload_history_names_files_and_keeps_rest_rejections(fleet):
    """Accepted uploads by the file's own name, REST rejections with their reasons, an empty
    file said to be one (from the page and from the API alike)."""
    c = fleet["client"]
    key = {"Authorization": f"Bearer {fleet['key_a']}"}
    c.cookies.clear()
    files = {"file": ("ground-station-empty.zip", io.BytesIO(b""), "application/zip")}
    r = c.post("/api/v1/flights", files=files, headers=key)
    assert r.status_code == 422 and r.json()["reason"] == "empty_file"
    token = login(c, "d-engineer")
    files = {"file": ("page-empty.zip", io.BytesIO(b""), "application/zip")}
    r = c.post("/upload/file", files=files, headers={"X-CSRF-Token": token})
    assert r.status_code == 422 and r.json()["reason"] == "empty_file"
    history = c.get("/upload").text.split('<table id="history"')[1]
    rows = {  # file name -> its history row
        re.search(r'<td class="userdata">(?:<a [^>]*>)?([^<]+)', tr).group(1): tr
        for tr in history.split("<tr ")[1:]
    }
    api_row, page_row = rows["ground-station-empty.zip"], rows["page-empty.zip"]
    assert 'data-reason="empty_file"' in api_row and "empty file" in api_row
    assert "via the API" in api_row and "station" in api_row
    assert "via the API" not in page_row and "d-engineer" in page_row and "(422)" in page_row
    assert "unrecognised" not in api_row + page_row
    accepted = rows["flight.zip"]  # the fleet's uploads, by the name their client gave
    assert 'href="/flights/fl_' in accepted and f"{TAIL} {TAIL}-" in accepted
    c.cookies.set("navhealth_lang", "ru")
    try:
        ru = c.get("/upload").text
        assert "пустой файл" in ru and "через API" in ru
    finally:
        c.cookies.set("navhealth_lang", "en")


def test_jobs_retry_is_admin_only(fleet):
    c = fleet["client"]
    token = login(c, "d-engineer")
    jobs = re.findall(r"<td>(job_[0-9a-f]+)</td>", c.get("/jobs").text)
    assert len(jobs) >= 4
    r = c.post(f"/jobs/{jobs[0]}/retry", data={"csrf_token": token})
    assert r.status_code == 403
    token = login(c, "d-admin")
    r = c.post(f"/jobs/{jobs[0]}/retry", data={"csrf_token": token})
    assert r.status_code == 422  # succeeded jobs are not retried
