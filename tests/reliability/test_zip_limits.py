"""Issue 16 H1: every reader and sniffer bounds what an archive may expand to (zip bombs)."""

from __future__ import annotations

import tracemalloc

import pytest

from navhealth.flightlog import DEFAULT_LIMITS, FlightLogError, detect_format, read_any
from navhealth.flightlog.limits import EXPANSION_FACTOR, MAX_EXPANDED_BYTES, MIB, for_upload

from . import bombs

#: a ratio bomb's expanded size (within the default 1 GiB: the ratio limit must stop it)
BOMB = 32 * MIB
#: an upload limit of 256 KiB: archives may expand to 2 MiB in all
LOW = for_upload(256 << 10)


def _problems(source, limits=LOW):
    with pytest.raises(FlightLogError) as err:
        read_any(source, limits=limits)
    return err.value.problems


def _one(problems, text):
    hits = [p for p in problems if text in p.message]
    assert hits, [str(p) for p in problems]
    return hits[0]


def test_for_upload_scales_and_caps_the_expanded_size():
    assert for_upload(1 << 20).max_total_bytes == EXPANSION_FACTOR << 20
    assert for_upload(512 << 20).max_total_bytes == MAX_EXPANDED_BYTES == 1 << 30
    assert for_upload(512 << 20).max_member_bytes == 1 << 30
    assert LOW.max_total_bytes == 2 * MIB


@pytest.mark.parametrize(
    ("make", "member"),
    [
        (lambda: bombs.rtklib_bomb(BOMB), "imu.csv"),
        (lambda: bombs.kfgins_bomb(BOMB), "imu.txt"),
        (lambda: bombs.v1_bomb("imu.csv", bombs.repeat(b"t\n", b"0,0,0\n", BOMB)), "imu.csv"),
    ],
    ids=["rtklib", "kfgins", "v1"],
)
def test_ratio_bomb_is_refused_naming_the_member_and_limit(tmp_path, make, member):
    path = tmp_path / "bomb.zip"
    path.write_bytes(make())
    assert path.stat().st_size < 128 << 10  # a few kB sent ...
    tracemalloc.start()
    try:
        probs = _problems(path, DEFAULT_LIMITS)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    p = _one(probs, "compression ratio")
    assert p.member == member and "limit of 200" in p.message
    assert peak < 2 * MIB, peak  # ... and the 32 MiB it expands to are never allocated


@pytest.mark.parametrize("fmt", ["rtklib", "kfgins", "v1"])
def test_size_limit_holds_for_honestly_compressed_members(tmp_path, fmt):
    big = bombs.digits(3 * MIB)  # ~2:1 like a real log, above the 2 MiB limit
    if fmt == "rtklib":
        blob = bombs.zip_of(
            {
                "sol.pos": bombs.POS_HEAD,
                "imu.tag": bombs.TAG_HEAD + bytes(16),
                "imu.csv": bombs.IMU7_LINE * 4 + big,
            }
        )
        member = "imu.csv"
    elif fmt == "kfgins":
        blob = bombs.zip_of({"imu.txt": bombs.KF_IMU_LINE * 30 + big, "gnss.txt": bombs.KF_GNSS})
        member = "imu.txt"
    else:
        blob = bombs.v1_bomb("imu.csv", big)
        member = "imu.csv"
    path = tmp_path / "big.zip"
    path.write_bytes(blob)
    p = _one(_problems(path), "exceeds the limit of 2097152 bytes")
    assert p.member == member
    # the same archive under the default limits is not refused for its size
    with pytest.raises(FlightLogError) as err:
        read_any(path)
    assert not [q for q in err.value.problems if "limit" in q.message]


def test_many_empty_members_are_refused_before_any_walk(tmp_path):
    path = tmp_path / "many.zip"
    path.write_bytes(bombs.many_empty_members(20_000))
    tracemalloc.start()
    try:
        probs = _problems(path)
        assert detect_format(path) == "navhealth.flightlog/1"  # sniffers do not walk it
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    _one(probs, "archive lists 20000 members; at most 16 allowed")
    # walking 20 000 entries builds 20 000 ZipInfo objects (~10 MB); the refusal reads 64 kB
    assert peak < 1 * MIB, peak


@pytest.mark.parametrize("magic", [b"\xa3\x95\x80", b"ULog\x01\x12\x35"], ids=["dataflash", "ulog"])
def test_binary_log_over_the_limit_is_not_read(tmp_path, magic):
    path = tmp_path / "big.bin"
    path.write_bytes(magic + bytes(3 * MIB))
    tracemalloc.start()
    try:
        probs = _problems(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    p = _one(probs, "the limit is 2097152 bytes")
    assert p.member == "big.bin"
    assert peak < 1 * MIB, peak
