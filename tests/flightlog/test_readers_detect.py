"""Format detection by content: files renamed to misleading extensions still read right."""

from __future__ import annotations

import shutil

import pytest
from _realdata import real, rtklib_zip

from navhealth.flightlog import FlightLogError, detect_format, read_any

CASES = [
    ("px4-pyulog/test/sample_log_small.ulg", "log.BIN", "px4.ulog"),
    ("ardupilot-erlerobot-logs/pxf/copter/17-11-2014/119.BIN", "log.ulg", "ardupilot.dataflash"),
    ("ardupilot-pymavlink/tests/test.BIN", "flight.zip", "ardupilot.dataflash"),
]


@pytest.mark.parametrize(("rel", "fake", "fmt"), CASES)
def test_detect_by_content(tmp_path, rel, fake, fmt):
    dst = tmp_path / fake
    shutil.copy(real(rel), dst)
    assert detect_format(dst) == fmt
    assert detect_format(dst.read_bytes()) == fmt
    assert read_any(dst).manifest.extra["source_format"] == fmt


def test_rtklib_zip_detected_and_v1_untouched(tmp_path):
    z = rtklib_zip(tmp_path, "walk")
    renamed = tmp_path / "walk.ulg"
    shutil.copy(z, renamed)
    assert detect_format(renamed) == "rtklib.pos+imu"


def test_upload_fields_override_defaults(tmp_path):
    log = read_any(
        real("ardupilot-erlerobot-logs/pxf/copter/17-11-2014/119.BIN"),
        tail="EC-XYZ",
        flight_id="EC-XYZ-119",
    )
    assert (log.manifest.tail, log.manifest.flight_id) == ("EC-XYZ", "EC-XYZ-119")


def test_unknown_content(tmp_path):
    p = tmp_path / "x.ulg"
    p.write_bytes(b"hello, not a log\n" * 10)
    with pytest.raises(FlightLogError) as info:
        read_any(p)
    msg = info.value.problems[0].message
    assert "px4.ulog" in msg and "ardupilot.dataflash" in msg and "kf-gins.text" in msg


@pytest.mark.parametrize("as_bytes", [False, True])
def test_empty_file_is_said_to_be_empty(tmp_path, as_bytes):
    p = tmp_path / "flight.zip"
    p.write_bytes(b"")
    with pytest.raises(FlightLogError) as info:
        read_any(b"" if as_bytes else p)
    assert [q.message for q in info.value.problems] == ["empty file (0 bytes)"]
    assert detect_format(p) is None
