"""A simulated 1 h flight uploaded through the service reports what `navhealth analyze` does."""

from __future__ import annotations

import json

import pytest

from navhealth.cli import main as cli_main

from .helpers import auth, flight_zip, make_org, upload, wait_job

VOLATILE: set[str] = set()  # the report has no wall-clock fields today; list any added later


@pytest.mark.slow
def test_uploaded_1h_flight_report_equals_cli_analyze(client, settings, tmp_path):
    if "postgresql" in settings.database_url:
        pytest.skip("the comparison needs one backend; it runs on SQLite")
    _, key = make_org(settings.database_url)
    data = flight_zip(61, tail="EQ-1", duration_s=3600.0)
    ids = upload(client, key, data).json()
    job = wait_job(client, key, ids["job"], timeout=300)
    assert job["status"] == "succeeded", job
    served = client.get(f"/api/v1/flights/{ids['flight']}/report", headers=auth(key)).json()
    log_path, model_path, out = tmp_path / "f.zip", tmp_path / "m.json", tmp_path / "r.json"
    log_path.write_bytes(data)
    model_path.write_text(json.dumps(served["model_used"]))  # the same model, explicitly
    assert cli_main(["analyze", str(log_path), "--model", str(model_path), "--json", str(out)]) == 0
    expected = json.loads(out.read_text())
    for k in VOLATILE:
        served.pop(k, None), expected.pop(k, None)
    assert served == expected
    assert served["duration_s"] == pytest.approx(3600.0, abs=0.02)
