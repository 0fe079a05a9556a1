"""Opening a flight-log ZIP safely: member names, sizes, ratios, bounded reads (private)."""

from __future__ import annotations

import io
import zipfile
import zlib
from collections.abc import Collection
from pathlib import Path
from typing import BinaryIO

from ._collect import Collector
from ._zipguard import ZipLimitError, directory_problem, read_member
from .limits import Limits

MANIFEST = "manifest.json"
#: every member a v1 archive may hold, in writing order
ALLOWED = (MANIFEST, "imu.csv", "gnss.csv", "air.csv", "truth.csv")
REQUIRED = (MANIFEST, "imu.csv", "gnss.csv")
_SUPPORTED = {
    zipfile.ZIP_STORED: "stored",
    zipfile.ZIP_DEFLATED: "deflate",
    zipfile.ZIP_BZIP2: "bzip2",
    zipfile.ZIP_LZMA: "lzma",
}
_CHUNK = 8 << 20
_ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, OSError, RuntimeError, ValueError)


def _binary(source: str | Path | bytes | BinaryIO, out: Collector) -> BinaryIO | None:
    if isinstance(source, bytes | bytearray | memoryview):
        return io.BytesIO(bytes(source))
    if isinstance(source, str | Path):
        try:
            return open(source, "rb")  # noqa: SIM115 - closed by the caller
        except OSError as exc:
            out.add(None, f"cannot open {str(source)!r}: {exc.strerror or exc}")
            return None
    try:
        if source.seekable():
            return source
        return io.BytesIO(source.read())
    except (OSError, AttributeError, ValueError) as exc:
        out.add(None, f"cannot read the source: {exc}")
        return None


def _bad_name(name: str) -> bool:
    return (
        "/" in name
        or "\\" in name
        or name in ("", ".", "..")
        or (len(name) > 1 and name[1] == ":")
        or "\x00" in name
    )


def read_members(
    source: str | Path | bytes | BinaryIO,
    limits: Limits,
    out: Collector,
    skip: Collection[str] = (),
) -> dict[str, bytes]:
    """The allowed members' bytes; every archive-level problem goes to ``out``.

    Members named in ``skip`` are checked in the directory like the others but not
    decompressed (nor returned).
    """
    fh = _binary(source, out)
    if fh is None:
        return {}
    close = isinstance(source, str | Path)
    try:
        why = directory_problem(fh, limits)  # before ZipFile walks the directory
        if why is not None:
            out.add(None, why)
            return {}
        try:
            zf = zipfile.ZipFile(fh)
        except (zipfile.BadZipFile, zipfile.LargeZipFile, *_ZIP_ERRORS) as exc:
            out.add(None, f"not a ZIP archive ({exc})")
            return {}
        with zf:
            return _read(zf, limits, out, skip)
    finally:
        if close:
            fh.close()


def _read(
    zf: zipfile.ZipFile, limits: Limits, out: Collector, skip: Collection[str]
) -> dict[str, bytes]:
    infos = zf.infolist()
    if len(infos) > limits.max_members:
        out.add(None, f"archive lists {len(infos)} members; at most {limits.max_members} allowed")
        return {}
    counts: dict[str, int] = {}
    for info in infos:
        counts[info.filename] = counts.get(info.filename, 0) + 1
    wanted: list[zipfile.ZipInfo] = []
    total = 0
    for info in infos:
        name = info.filename
        if _bad_name(name):
            out.add(
                name,
                "member name has path components (only the bare names "
                f"{', '.join(ALLOWED)} are allowed)",
            )
            continue
        if name not in ALLOWED:
            out.add(name, f"unexpected member (allowed: {', '.join(ALLOWED)})")
            continue
        if counts[name] > 1:
            if info is next(i for i in infos if i.filename == name):
                out.add(name, f"duplicate member ({counts[name]} entries with this name)")
            continue
        if info.flag_bits & 0x1:
            out.add(name, "member is encrypted")
            continue
        if info.compress_type not in _SUPPORTED:
            out.add(
                name,
                f"unsupported compression method {info.compress_type} "
                f"(supported: {', '.join(_SUPPORTED.values())})",
            )
            continue
        limit = limits.max_manifest_bytes if name == MANIFEST else limits.max_member_bytes
        if info.file_size > limit:
            out.add(
                name, f"uncompressed size {info.file_size} bytes exceeds the limit of {limit} bytes"
            )
            continue
        if info.file_size > limits.ratio_min_bytes and (
            info.file_size > limits.max_ratio * info.compress_size
        ):
            ratio = info.file_size / max(info.compress_size, 1)
            out.add(
                name,
                f"compression ratio {ratio:.0f} exceeds the limit of "
                f"{limits.max_ratio:g} (possible zip bomb)",
            )
            continue
        total += info.file_size
        wanted.append(info)
    if total > limits.max_total_bytes:
        out.add(
            None,
            f"members expand to {total} bytes in all; the limit is {limits.max_total_bytes} bytes",
        )
        return {}
    for name in REQUIRED:
        if name not in counts:
            out.add(name, "required member is missing")
    data: dict[str, bytes] = {}
    budget = limits.max_total_bytes
    for info in wanted:
        if info.filename in skip:
            continue
        blob = _read_bounded(zf, info, limits, budget, out)
        if blob is not None:
            data[info.filename] = blob
            budget -= len(blob)
    return data


def _read_bounded(
    zf: zipfile.ZipFile, info: zipfile.ZipInfo, limits: Limits, budget: int, out: Collector
) -> bytes | None:
    """Decompress one member within the limits (:func:`_zipguard.read_member`), as a problem
    of the log instead of an exception."""
    name = info.filename
    limit = limits.max_manifest_bytes if name == MANIFEST else limits.max_member_bytes
    try:
        blob = read_member(zf, info, limits, budget, member_limit=limit)
    except ZipLimitError as exc:
        out.add(name, f"{exc.message} (the ZIP header understates it)")
        return None
    except _ZIP_ERRORS as exc:
        out.add(name, f"corrupt member ({exc})")
        return None
    if len(blob) != info.file_size:
        out.add(
            name, f"member holds {len(blob)} bytes but the ZIP directory declares {info.file_size}"
        )
        return None
    return blob
