"""What every ZIP reader and sniffer checks before trusting an archive (private).

* :func:`directory_problem` reads the end-of-central-directory record (and its ZIP64 form)
  and refuses an archive that lists more entries, or a bigger directory, than the limits
  allow *before* :class:`zipfile.ZipFile` walks it: 100 000 empty members cost nothing.
* :func:`read_member` decompresses one member in chunks and stops as soon as it outgrows
  its size limit, the remaining budget or ``max_ratio`` x its compressed size, so a lying
  header or a zip bomb can never make it allocate more than the limit.
"""

from __future__ import annotations

import io
import struct
import zipfile
import zlib
from pathlib import Path
from typing import BinaryIO

from .limits import Limits

_EOCD = b"PK\x05\x06"
_EOCD_LEN = 22
_LOC64 = b"PK\x06\x07"
_LOC64_LEN = 20
_EOCD64 = b"PK\x06\x06"
_EOCD64_LEN = 56
_CHUNK = 1 << 20
#: what a damaged archive raises while it is opened or read
ZIP_ERRORS: tuple[type[BaseException], ...] = (
    zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, OSError,
    RuntimeError, ValueError, NotImplementedError, struct.error,
)  # fmt: skip


class ZipLimitError(Exception):
    """An archive exceeds a limit; ``member`` names the member (None: the whole archive)."""

    def __init__(self, member: str | None, message: str) -> None:
        super().__init__(f"{member}: {message}" if member else message)
        self.member = member
        self.message = message


#: a damaged archive or one over a limit: what a sniffer answers "not this format" to
ZIP_OR_LIMIT_ERRORS: tuple[type[BaseException], ...] = (ZipLimitError, *ZIP_ERRORS)


def _declared(fh: BinaryIO) -> tuple[int, int] | None:
    """(entries, directory bytes) the end record declares; None without an end record."""
    fh.seek(0, io.SEEK_END)
    size = fh.tell()
    tail_len = min(size, _EOCD_LEN + 0xFFFF)
    fh.seek(size - tail_len)
    tail = fh.read(tail_len)
    at = tail.rfind(_EOCD)
    if at < 0 or len(tail) - at < _EOCD_LEN:
        return None
    entries, cd_size, cd_offset = struct.unpack_from("<HLL", tail, at + 10)
    if entries != 0xFFFF and cd_size != 0xFFFFFFFF and cd_offset != 0xFFFFFFFF:
        return entries, cd_size
    # ZIP64: the locator sits just before the end record, the ZIP64 record before that
    loc = at - _LOC64_LEN
    rec = loc - _EOCD64_LEN
    if rec < 0 or tail[loc : loc + 4] != _LOC64 or tail[rec : rec + 4] != _EOCD64:
        return entries, cd_size
    entries64, cd_size64 = struct.unpack_from("<QQ", tail, rec + 32)
    return int(entries64), int(cd_size64)


def directory_problem(fh: BinaryIO, limits: Limits) -> str | None:
    """Why the archive in ``fh`` must not be opened (too many entries), or None."""
    pos = fh.tell()
    try:
        got = _declared(fh)
    except (OSError, struct.error):
        return None  # unreadable: zipfile reports it with its own reason
    finally:
        fh.seek(pos)
    if got is None:
        return None
    entries, cd_size = got
    if entries > limits.max_members:
        return f"archive lists {entries} members; at most {limits.max_members} allowed"
    if cd_size > limits.max_directory_bytes:
        return (
            f"archive directory is {cd_size} bytes; the limit is {limits.max_directory_bytes} "
            "bytes (too many or too long member names)"
        )
    return None


def open_zip(source: Path | str | bytes, limits: Limits) -> zipfile.ZipFile:
    """Open ``source`` as a ZIP after the directory checks.

    Raises
    ------
    ZipLimitError
        The archive lists too many entries (checked before any walk).
    zipfile.BadZipFile, OSError ...
        Any of :data:`ZIP_ERRORS` for a damaged archive.
    """
    if isinstance(source, bytes):
        fh: BinaryIO = io.BytesIO(source)
        why = directory_problem(fh, limits)
    else:
        with open(source, "rb") as f:
            why = directory_problem(f, limits)
    if why is not None:
        raise ZipLimitError(None, why)
    zf = zipfile.ZipFile(fh if isinstance(source, bytes) else source)
    n = len(zf.infolist())
    if n > limits.max_members:  # a directory that understates its count
        zf.close()
        raise ZipLimitError(
            None, f"archive lists {n} members; at most {limits.max_members} allowed"
        )
    return zf


def check_declared(infos: list[zipfile.ZipInfo], limits: Limits) -> None:
    """Refuse members whose declared sizes or ratios exceed the limits (before reading)."""
    total = 0
    for info in infos:
        if info.file_size > limits.max_member_bytes:
            raise ZipLimitError(
                info.filename,
                f"uncompressed size {info.file_size} bytes exceeds the limit of "
                f"{limits.max_member_bytes} bytes",
            )
        if info.file_size > limits.ratio_min_bytes and (
            info.file_size > limits.max_ratio * info.compress_size
        ):
            ratio = info.file_size / max(info.compress_size, 1)
            raise ZipLimitError(
                info.filename,
                f"compression ratio {ratio:.0f} exceeds the limit of {limits.max_ratio:g} "
                "(possible zip bomb)",
            )
        total += info.file_size
    if total > limits.max_total_bytes:
        raise ZipLimitError(
            None,
            f"members expand to {total} bytes in all; the limit is {limits.max_total_bytes} bytes",
        )


def read_member(
    zf: zipfile.ZipFile,
    info: zipfile.ZipInfo,
    limits: Limits,
    budget: int | None = None,
    member_limit: int | None = None,
) -> bytes:
    """The member's bytes, decompressed within the limits (see the module docstring).

    ``member_limit`` replaces ``limits.max_member_bytes`` for this member (the manifest's own
    smaller limit); reading stops as soon as the member outgrows any limit (lying headers).

    Raises
    ------
    ZipLimitError
        The member expands beyond its limit (the message names the limit).
    """
    cap = min(
        limits.max_member_bytes if member_limit is None else member_limit,
        limits.max_total_bytes if budget is None else budget,
        max(limits.ratio_min_bytes, int(limits.max_ratio * info.compress_size)),
    )
    chunks: list[bytes] = []
    size = 0
    # an honest header's size in one read (no chunk joins: 0.1 s on a 1 h log), still within
    # the cap; a header that understates the size is caught by the chunked reads after it
    first = min(info.file_size + 1, cap + 1) if info.file_size > 0 else _CHUNK
    with zf.open(info) as fh:
        while True:
            chunk = fh.read(first if not chunks else min(_CHUNK, cap + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > cap:
                raise ZipLimitError(
                    info.filename,
                    f"member expands beyond {cap} bytes while being read (limits: "
                    f"{limits.max_member_bytes} bytes per member, {limits.max_total_bytes} in "
                    f"all, compression ratio {limits.max_ratio:g})",
                )
    return chunks[0] if len(chunks) == 1 else b"".join(chunks)


def read_members(
    zf: zipfile.ZipFile, infos: list[zipfile.ZipInfo], limits: Limits
) -> dict[str, bytes]:
    """Several members' bytes within one total budget (declared sizes checked first)."""
    check_declared(infos, limits)
    out: dict[str, bytes] = {}
    budget = limits.max_total_bytes
    for info in infos:
        blob = read_member(zf, info, limits, budget)
        budget -= len(blob)
        out[info.filename] = blob
    return out
