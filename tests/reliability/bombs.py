"""Small generated zip bombs of every ZIP-based format (a few MB expanded, a few kB sent)."""

from __future__ import annotations

import io
import random
import struct
import zipfile

POS_HEAD = b"% program : RTKLIB\n%  GPST                  latitude(deg) longitude(deg)\n"
TAG_HEAD = b"TIMETAG" + bytes(69)
IMU7_LINE = b"0.0,0.0,-1.0,0.0,0.0,0.0,10\n"
KF_IMU_LINE = b"100.0 0 0 0 0 0 0\n"
KF_GNSS = b"".join(b"%d.0 30.5 114.3 20.0 1.0 1.0 1.0\n" % (100 + i) for i in range(5))


def zip_of(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, blob in members.items():
            zf.writestr(name, blob)
    return buf.getvalue()


def repeat(head: bytes, line: bytes, size: int) -> bytes:
    """``head`` then ``line`` repeated to ``size`` bytes: compresses about 1000:1."""
    return head + line * ((size - len(head)) // len(line))


def digits(size: int, seed: int = 1) -> bytes:
    """CSV-like numeric text that compresses only ~2:1 like real logs (a size, not a ratio bomb)."""
    rng = random.Random(seed)
    line_count = size // 40
    rows = (",".join(f"{rng.random():.6f}" for _ in range(4)) + "\n" for _ in range(line_count))
    return "".join(rows).encode()[:size]


def v1_bomb(member: str, blob: bytes) -> bytes:
    """A v1 archive whose ``member`` is ``blob`` (manifest present so v1 reads it)."""
    members = {
        "manifest.json": b'{"format": "navhealth.flightlog", "version": 1}',
        "imu.csv": b"t\n",
        "gnss.csv": b"t\n",
    }
    members[member] = blob
    return zip_of(members)


def rtklib_bomb(size: int) -> bytes:
    """RTKLIB set whose IMU CSV expands to ``size`` bytes (sniffed as RTKLIB from its head)."""
    return zip_of(
        {
            "sol.pos": POS_HEAD,
            "imu.tag": TAG_HEAD + bytes(16),
            "imu.csv": repeat(b"", IMU7_LINE, size),
        }
    )


def kfgins_bomb(size: int) -> bytes:
    """KF-GINS set whose IMU text expands to ``size`` bytes (sniffed as KF-GINS)."""
    return zip_of({"imu.txt": repeat(b"", KF_IMU_LINE, size), "gnss.txt": KF_GNSS})


def many_empty_members(n: int) -> bytes:
    """A ZIP of ``n`` empty stored members (the directory walk is the attack)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for i in range(n):
            zf.writestr(f"{i}", b"")
    return buf.getvalue()


def understate_size(blob: bytes, name: bytes, size: int) -> bytes:
    """The archive with ``name``'s uncompressed size understated in the central directory."""
    b = bytearray(blob)
    j = 0
    while True:
        j = b.find(b"PK\x01\x02", j)
        n = struct.unpack_from("<H", b, j + 28)[0]
        if bytes(b[j + 46 : j + 46 + n]) == name:
            struct.pack_into("<I", b, j + 24, size)
            return bytes(b)
        j += 4


def low_entropy(size: int, seed: int = 1) -> bytes:
    """Numeric lines drawn from a few hundred: compresses ~20:1, under the ratio limit."""
    rng = random.Random(seed)
    pool = [
        f"{rng.random():.6f},{rng.random():.6f},{rng.random():.6f}\n".encode() for _ in range(256)
    ]
    out = bytearray()
    while len(out) < size:
        out += rng.choice(pool)
    return bytes(out[:size])
