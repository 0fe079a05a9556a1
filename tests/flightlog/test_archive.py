"""Archive-level problems: not a ZIP, member names, sizes, zip bombs, lying headers."""

from __future__ import annotations

import io
import struct
import zipfile

from conftest import find, problems_of
from factories import good_members, make_zip

from navhealth.flightlog import Limits, read_flightlog


def test_good_hand_made_archive_reads():
    assert read_flightlog(make_zip(good_members())).imu.t.size == 500


def test_not_a_zip(tmp_path):
    probs = problems_of(b"t,dvx\n1,2\n")
    find(probs, "not a ZIP archive", member=None)
    find(problems_of(tmp_path / "missing.zip"), "cannot open", member=None)


def test_path_components_and_unexpected_members():
    members = good_members()
    members["../evil.csv"] = "x"
    members["/etc/passwd"] = "x"
    members["sub/imu.csv"] = "x"
    members["notes.txt"] = "x"
    probs = problems_of(make_zip(members))
    for name in ("../evil.csv", "/etc/passwd", "sub/imu.csv"):
        find(probs, "path components", member=name)
    find(probs, "unexpected member", member="notes.txt")


def test_duplicate_and_missing_members():
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, blob in good_members(gnss_csv=None).items():
            zf.writestr(name, blob)
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # zipfile warns about the duplicate name
            zf.writestr("imu.csv", "t\n")
    probs = problems_of(buf.getvalue())
    find(probs, "duplicate member (2 entries", member="imu.csv")
    find(probs, "required member is missing", member="gnss.csv")


def test_zip_bomb_by_declared_ratio_and_size():
    bomb = b"0" * (50 << 20)  # 50 MiB of one byte: deflates about 1000:1
    probs = problems_of(make_zip(good_members(air_csv=bomb)))
    find(probs, "compression ratio", member="air.csv")
    small = Limits(max_member_bytes=10_000)
    probs = problems_of(make_zip(good_members()), limits=small)
    find(probs, "exceeds the limit of 10000 bytes", member="imu.csv")
    probs = problems_of(make_zip(good_members()), limits=Limits(max_total_bytes=20_000))
    find(probs, "in all; the limit is 20000", member=None)


def _patch_sizes(blob: bytes, name: bytes, size: int) -> bytes:
    """Understate a member's uncompressed size in both its local and central headers."""
    b = bytearray(blob)
    i = b.find(b"PK\x03\x04" + b[4:4])  # first local header; find ours by name
    while True:
        i = b.find(b"PK\x03\x04", i)
        n = struct.unpack_from("<H", b, i + 26)[0]
        if bytes(b[i + 30 : i + 30 + n]) == name:
            struct.pack_into("<I", b, i + 22, size)
            break
        i += 4
    j = 0
    while True:
        j = b.find(b"PK\x01\x02", j)
        n = struct.unpack_from("<H", b, j + 28)[0]
        if bytes(b[j + 46 : j + 46 + n]) == name:
            struct.pack_into("<I", b, j + 24, size)
            break
        j += 4
    return bytes(b)


def test_lying_header_does_not_bypass_the_limits():
    bomb = b"0" * (8 << 20)
    blob = _patch_sizes(make_zip(good_members(air_csv=bomb)), b"air.csv", 1000)
    with zipfile.ZipFile(io.BytesIO(blob)) as zf:
        assert zf.getinfo("air.csv").file_size == 1000  # the directory now lies
    probs = problems_of(blob)
    p = find(probs, "", member="air.csv")
    assert "corrupt" in p.message or "expands" in p.message


def test_too_many_members():
    members = {f"m{i}.csv": "x" for i in range(20)}
    find(problems_of(make_zip(members)), "at most 16 allowed", member=None)


def test_encrypted_flag_is_refused():
    blob = bytearray(make_zip(good_members()))
    j = blob.find(b"PK\x01\x02")  # central entry of manifest.json: set the encryption bit
    struct.pack_into("<H", blob, j + 8, struct.unpack_from("<H", blob, j + 8)[0] | 1)
    find(problems_of(bytes(blob)), "encrypted", member="manifest.json")
