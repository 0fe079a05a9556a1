"""The navhealth command line: exit codes, messages, outputs (run as a real subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

EXE = [sys.executable, "-m", "navhealth.cli"]


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*EXE, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture(scope="module")
def flight(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "f.zip"
    r = run("simulate", str(out), "--duration", "600", "--seed", "3", "--truth",
            "--fault", "accel_y:step:300:20sigma")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "wrote" in r.stdout and "1 fault(s)" in r.stdout
    return out


def test_help_on_every_command():
    for cmd in ("", "simulate", "validate", "analyze", "identify", "calibrate"):
        r = run(*([cmd] if cmd else []), "--help")
        assert r.returncode == 0 and "usage" in r.stdout.lower(), (cmd, r.stderr)


def test_validate_good_and_bad(flight, tmp_path):
    r = run("validate", str(flight))
    assert r.returncode == 0 and "600" in r.stdout and r.stdout.count("\n") == 1
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(flight) as src, zipfile.ZipFile(bad, "w") as dst:
        for name in src.namelist():
            data = src.read(name)
            if name == "imu.csv":
                lines = data.split(b"\n")
                lines[5] = b"abc," + lines[5].split(b",", 1)[1]
                data = b"\n".join(lines)
            dst.writestr(name, data)
        dst.writestr("../evil.txt", b"x")
    r = run("validate", str(bad))
    assert r.returncode == 2
    assert "imu.csv line 6" in r.stderr and "evil.txt" in r.stderr
    assert "Traceback" not in r.stderr
    r = run("validate", str(tmp_path / "missing.zip"))
    assert r.returncode == 2 and "no such file" in r.stderr


def test_simulate_rejects_a_bad_fault(tmp_path):
    r = run("simulate", str(tmp_path / "x.zip"), "--duration", "600", "--fault", "accel_x:boom:1:2")
    assert r.returncode == 2 and "unknown kind 'boom'" in r.stderr
    assert not (tmp_path / "x.zip").exists()


def test_simulate_timing_and_lever_arm_flags(tmp_path):
    out = tmp_path / "async.zip"
    r = run("simulate", str(out), "--duration", "600", "--gnss-hz", "20", "--gnss-phase",
            "0.013", "--gnss-jitter", "0.002", "--gnss-latency", "0.1", "--lever-arm",
            "10,0,-1.5")  # fmt: skip
    assert r.returncode == 0, r.stderr
    with zipfile.ZipFile(out) as z:
        gnss = json.loads(z.read("manifest.json"))["gnss"]
    assert gnss["lever_arm_m"] == [10.0, 0.0, -1.5] and gnss["latency_s"] == 0.1
    r = run("simulate", str(tmp_path / "x.zip"), "--duration", "600", "--lever-arm", "1,2")
    assert r.returncode == 2 and "--lever-arm must be X,Y,Z" in r.stderr
    r = run("simulate", str(tmp_path / "y.zip"), "--duration", "600", "--gnss-phase", "0.5")
    assert r.returncode == 2 and "gnss_phase_s must be in" in r.stderr


def test_simulate_profile_correlated_gnss_and_mismatch_flags(tmp_path):
    out = tmp_path / "jet.zip"
    r = run("simulate", str(out), "--duration", "120", "--profile", "fast-jet", "--airborne",
            "--gnss-correlated", "2:60", "--gnss-multipath", "10:3", "--imu-mismatch",
            "strong+g", "--truth")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "fast-jet profile" in r.stderr and "12001 IMU / 1201 GNSS rows" in r.stdout
    with zipfile.ZipFile(out) as z:
        ini = json.loads(z.read("manifest.json"))["initial"]
    assert abs((ini["vn"] ** 2 + ini["ve"] ** 2) ** 0.5 - 190.0) < 1e-6  # airborne at 190 m/s
    for flags, msg in (
        (["--profile", "glider"], "invalid choice"),
        (["--profile", "transport", "--duration", "120"], "duration_s must be in"),
        (["--gnss-correlated", "2"], "--gnss-correlated must be"),
        (["--imu-mismatch", "wild"], "--imu-mismatch must be one of"),
    ):
        r = run("simulate", str(tmp_path / "x.zip"), "--duration", "600", *flags)
        assert r.returncode == 2 and msg in r.stderr, (flags, r.stderr)


def test_analyze_writes_report_trajectory_and_plots(flight, tmp_path):
    js, tr, plots = tmp_path / "r.json", tmp_path / "t.csv", tmp_path / "figs"
    r = run("analyze", str(flight), "--json", str(js), "--trajectory", str(tr),
            "--plots", str(plots))  # fmt: skip
    assert r.returncode == 0, r.stderr
    doc = json.loads(js.read_text())
    assert doc["schema"] == "navhealth.report/1"
    ay = doc["sensors"]["accel_y"]
    assert ay["state"] == "failed"
    # a causal first violation after the step at 300 s, the onset estimate not after it
    assert 300.0 <= ay["first_violation_s"] <= 360.0
    assert ay["onset_s"] <= ay["first_violation_s"]
    assert "accel_y" in r.stdout and "failed" in r.stdout and "ADVISORY" in r.stdout
    assert "1st viol" in r.stdout and "onset s" in r.stdout
    assert "from about t = " in r.stdout
    assert "100%" in r.stderr  # progress was shown
    header = tr.read_text().split("\n", 1)[0].split(",")
    assert header[:4] == ["t", "lat_deg", "lon_deg", "alt_m"] and "heading_deg_f" in header
    assert (plots / "index.html").is_file() and (plots / "plotly.min.js").stat().st_size > 1e6
    assert (plots / "estimate_accel_y.html").is_file()


def test_analyze_with_unknown_model_is_a_clear_error(flight):
    r = run("analyze", str(flight), "--model", "no-such-preset")
    assert r.returncode == 2 and "neither a preset" in r.stderr


def test_identify_refuses_mixed_units(flight, tmp_path):
    other = tmp_path / "o.zip"
    assert run("simulate", str(other), "--duration", "600", "--seed", "4").returncode == 0
    # same IMU serial by default: make the second flight another unit
    with zipfile.ZipFile(other) as src:
        members = {n: src.read(n) for n in src.namelist()}
    man = json.loads(members["manifest.json"])
    man["imu"]["serial"] = "IMU-OTHER"
    members["manifest.json"] = json.dumps(man).encode()
    with zipfile.ZipFile(other, "w") as dst:
        for n, data in members.items():
            dst.writestr(n, data)
    r = run("identify", str(flight), str(other), "--out", str(tmp_path / "m.json"))
    assert r.returncode == 2 and "different IMU units" in r.stderr


def test_identify_writes_a_complete_model(flight, tmp_path):
    out = tmp_path / "m.json"
    r = run("identify", str(flight), "--out", str(out), "--method", "acf")
    assert r.returncode == 0, r.stderr
    model = json.loads(out.read_text())
    assert model["schema"] == "navhealth.sensor-model/1"
    assert set(model["accel"]) == {"x", "y", "z"} and "gnss" in model
    assert "provenance" in model and "ACF" in r.stdout


def test_identify_by_likelihood_leaves_failed_flights_out(flight, tmp_path):
    healthy = tmp_path / "h.zip"
    assert run("simulate", str(healthy), "--duration", "600", "--seed", "5").returncode == 0
    out = tmp_path / "m.json"
    r = run("identify", str(flight), str(healthy), "--out", str(out))  # likelihood by default
    assert r.returncode == 0, r.stderr
    assert "left out of the pool (accel_y failed" in r.stdout, r.stdout
    assert "flight 2/2" in r.stderr and "31 times" in r.stderr  # progress
    model = json.loads(out.read_text())
    prov = model["provenance"]
    assert prov["method"] == "likelihood" and len(prov["excluded"]) == 1
    assert len(prov["flights"]) == 1 and prov["flights"][0] not in prov["excluded"]
    for s in ("accel_x", "gyro_z"):
        entry = model["identified"][s]
        assert entry["likelihood"]["n_records"] == 1 and len(entry["likelihood"]["taus_s"]) == 6
        assert entry["adopted"] in (True, False) and entry["reason"]
    # only the failed flight: a complete model that says why nothing was identified
    r = run("identify", str(flight), "--out", str(out), "--jobs", "1")
    assert r.returncode == 0, r.stderr
    entry = json.loads(out.read_text())["identified"]["gyro_x"]
    assert entry["adopted"] is False and "every flight has a failed unit" in entry["reason"]
    assert "Traceback" not in r.stderr


def test_calibrate_into_cache_then_analyze_a_flight_of_that_profile(tmp_path, monkeypatch):
    """A 1 Hz GNSS flight is analysed with a warning under the packaged 10 Hz calibration; once
    `navhealth calibrate --cache` has made one for its rates (a small one here), the same
    analysis finds it and warns no more."""
    monkeypatch.setenv("NAVHEALTH_CALIBRATION_DIR", str(tmp_path / "cal"))
    log = tmp_path / "f1hz.zip"
    r = run("simulate", str(log), "--duration", "600", "--seed", "41", "--gnss-hz", "1",
            "--imu-hz", "50")  # fmt: skip
    assert r.returncode == 0, r.stderr
    r = run("analyze", str(log), "--json", str(tmp_path / "a.json"))
    assert r.returncode == 0, r.stderr
    assert "WARNING: tolerances" in r.stdout and "GNSS at 1 Hz" in r.stdout
    assert "--calibrate" in r.stdout  # the way out is named
    r = run("calibrate", "--cache", "--hours", "10", "--flight-s", "600", "--gnss-hz", "1",
            "--imu-hz", "50", "--seed0", "920000")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "cached for 50 Hz IMU, 1 Hz GNSS" in r.stdout
    r = run("analyze", str(log), "--json", str(tmp_path / "b.json"))
    assert r.returncode == 0, r.stderr
    assert "WARNING" not in r.stdout
    doc = json.loads((tmp_path / "b.json").read_text())
    assert doc["warnings"] == [] and doc["tolerances"]["sensors"]["applies"] is True


def test_calibrate_needs_somewhere_to_write():
    r = run("calibrate", "--hours", "10")
    assert r.returncode == 2 and "--out" in r.stderr
