"""Issue 16 L: pymavlink's damage reports go to the debug log, never to stdout/stderr."""

from __future__ import annotations

import logging
import random
import struct

import pytest

from navhealth.flightlog import FlightLogError, read_any
from navhealth.flightlog.readers import _quiet

FMT = b"\xa3\x95\x80" + struct.pack(
    "<BB4s16s64s", 0x80, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns"
)


def test_damaged_dataflash_prints_nothing_and_logs_at_debug(capfd, caplog):
    rng = random.Random(3)
    blob = FMT + bytes(rng.randrange(256) for _ in range(3000))  # a header, then garbage
    caplog.set_level(logging.DEBUG, logger="navhealth.flightlog.readers.dataflash")
    with pytest.raises(FlightLogError):
        read_any(blob)
    out, err = capfd.readouterr()  # file-descriptor level: C extensions' prints count too
    assert out == "" and err == ""
    msgs = [r.getMessage() for r in caplog.records if r.levelno == logging.DEBUG]
    reports = [m for m in msgs if m.startswith("pymavlink: bad header")]
    assert 10 <= len(reports) <= _quiet.MAX_LINES
    assert any("more output lines not logged" in m for m in msgs)


def test_output_capture_is_bounded(caplog):
    log = logging.getLogger("test.quiet")
    caplog.set_level(logging.DEBUG, logger="test.quiet")
    with _quiet.output_to_debug_log(log, "lib") as w:
        for i in range(1000):
            print(f"line {i}")
        print("no newline at the end", end="")
    assert w.lines == 1001
    msgs = [r.getMessage() for r in caplog.records]
    assert msgs[0] == "lib: line 0" and len(msgs) == _quiet.MAX_LINES + 1
    assert msgs[-1] == f"lib: {1001 - _quiet.MAX_LINES} more output lines not logged"
