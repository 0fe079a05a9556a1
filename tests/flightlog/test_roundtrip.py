"""Exact write -> read round trips, and the writer's own guarantees."""

from __future__ import annotations

import dataclasses
import io
import zipfile

import numpy as np
import pytest
from factories import make_log

from navhealth.flightlog import (
    FlightLog,
    Manifest,
    read_flightlog,
    summarize,
    write_flightlog,
)
from navhealth.flightlog._collect import Collector
from navhealth.flightlog._csv import format_csv, parse_csv


def assert_same(a: FlightLog, b: FlightLog) -> None:
    assert a.manifest == b.manifest
    for part in ("imu", "gnss", "air", "truth"):
        x, y = getattr(a, part), getattr(b, part)
        assert (x is None) == (y is None), part
        if x is None:
            continue
        for f in dataclasses.fields(x):
            u, v = getattr(x, f.name), getattr(y, f.name)
            assert (u is None) == (v is None), (part, f.name)
            if u is not None:
                assert u.dtype == np.float64 and u.shape == v.shape, (part, f.name)
                # bitwise equality (array_equal would also accept -0.0 == 0.0)
                assert u.tobytes() == v.tobytes(), (part, f.name)


@pytest.mark.parametrize(
    "opts",
    [
        {},
        {"sigma": True, "air": True, "tas": True, "truth": True},
        {"air": True, "attitude": False},
    ],
)
def test_round_trip_is_exact(opts, tmp_path):
    log = make_log(duration_s=12.0, seed=3, **opts)
    path = tmp_path / "log.zip"
    write_flightlog(path, log)
    assert_same(read_flightlog(path), log)
    assert list(tmp_path.iterdir()) == [path]  # no temporary left behind


def test_round_trip_of_manifest_extras_and_stored_archive():
    log = make_log(duration_s=3.0)
    m = dataclasses.replace(
        log.manifest,
        extra={"operator": "ACME", "imu": {"temperature_c": 21.5}},
        sensor_model=None,
        lever_arm_m=(1.25, -0.5, 0.1),
    )
    log = dataclasses.replace(log, manifest=m)
    buf = io.BytesIO()
    write_flightlog(buf, log, compress=False)
    with zipfile.ZipFile(io.BytesIO(buf.getvalue())) as zf:
        assert [i.compress_type for i in zf.infolist()] == [zipfile.ZIP_STORED] * 3
        assert '"temperature_c": 21.5' in zf.read("manifest.json").decode()
    assert_same(read_flightlog(buf.getvalue()), log)


def test_random_float64_bit_patterns_round_trip_through_csv():
    """Any finite float64, subnormals and extremes included, survives format -> parse."""
    rng = np.random.default_rng(11)
    bits = rng.integers(0, 2**64, size=60000, dtype=np.uint64)
    x = bits.view(np.float64)
    x = x[np.isfinite(x)]
    special = np.array(
        [
            0.0,
            -0.0,
            5e-324,
            -5e-324,
            2.2250738585072014e-308,
            1.7976931348623157e308,
            0.1,
            1 / 3,
            1e22,
            1e23,
            9007199254740993.0,
        ]
    )
    x = np.concatenate([special, x])
    x = x[: (x.size // 3) * 3].reshape(-1, 3)
    out = Collector(20)
    table = parse_csv("x.csv", format_csv(["t", "a", "b"], x), ["t", "a", "b"], [], out)
    assert not out.problems
    back = np.column_stack([table.columns[n] for n in ("t", "a", "b")])
    assert back.tobytes() == x.tobytes()


def test_equal_logs_give_identical_bytes():
    log = make_log(duration_s=2.0)
    a, b = io.BytesIO(), io.BytesIO()
    write_flightlog(a, log)
    write_flightlog(b, log)
    assert a.getvalue() == b.getvalue()


def test_writer_refuses_non_finite_and_mismatched_sigma(tmp_path):
    log = make_log(duration_s=2.0, sigma=True)
    dv = log.imu.dv.copy()
    dv[5, 1] = np.nan
    bad = dataclasses.replace(log, imu=dataclasses.replace(log.imu, dv=dv))
    with pytest.raises(ValueError, match="non-finite"):
        write_flightlog(tmp_path / "x.zip", bad)
    assert not list(tmp_path.iterdir())
    half = dataclasses.replace(log, gnss=dataclasses.replace(log.gnss, sigma_vel=None))
    with pytest.raises(ValueError, match="sigma"):
        write_flightlog(io.BytesIO(), half)


def test_summarize_names_the_essentials():
    log = make_log(duration_s=12.0, air=True, tas=True)
    text = summarize(log)
    assert "\n" not in text
    for part in (
        "RA-89001",
        "RA-89001-0042",
        "11.99 s",
        "100 Hz x 1200",
        "10 Hz x 120",
        "baro+TAS",
    ):
        assert part in text, (part, text)
    assert "air data: no" in summarize(make_log(duration_s=2.0))


def test_manifest_type_is_the_shared_dataclass():
    assert isinstance(read_flightlog(_bytes(make_log(duration_s=2.0))).manifest, Manifest)


def _bytes(log: FlightLog) -> bytes:
    buf = io.BytesIO()
    write_flightlog(buf, log)
    return buf.getvalue()


def test_truth_is_read_only_when_asked_for(tmp_path):
    """Analysis reads a simulated log without its truth member: the member is not even
    decompressed (a corrupt one goes unnoticed), and every other part is read the same."""
    from navhealth.flightlog import FlightLogError, read_any

    log = make_log(truth=True, air=True)
    path = tmp_path / "f.zip"
    write_flightlog(path, log)
    assert read_any(path, truth=False).truth is None and read_any(path).truth is not None
    skipped = read_flightlog(path, truth=False)
    assert skipped.truth is None
    assert_same(dataclasses.replace(skipped, truth=log.truth), read_flightlog(path))
    # the same archive with a truth member that is not CSV at all
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(bad, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            blob = b"\xff\x00 not csv" if info.filename == "truth.csv" else src.read(info)
            dst.writestr(info.filename, blob)
    assert read_flightlog(bad, truth=False).truth is None
    with pytest.raises(FlightLogError, match="truth.csv"):
        read_flightlog(bad)
