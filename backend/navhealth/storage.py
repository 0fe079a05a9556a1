"""Content-addressed store of raw flight logs under ``NAVHEALTH_DATA_DIR``.

Layout: ``raw/<sha[:2]>/<sha[2:4]>/<sha256>`` for stored logs, ``tmp/`` for uploads being
received (same file system, so the final step is an atomic rename). A file in ``raw/`` is
complete and fsynced: it is written to ``tmp/``, hashed while written, fsynced, renamed, and
the directory fsynced. Equal content is stored once, whoever uploads it.
"""

from __future__ import annotations

import hashlib
import os
import secrets
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from pathlib import Path

CHUNK = 1 << 20


class TooLarge(Exception):
    """The stream exceeded the size limit (the partial temp file is already removed)."""


@dataclass(frozen=True)
class TempUpload:
    """A received upload in ``tmp/``: hashed, fsynced, not yet in the store."""

    path: Path
    sha256: str
    size: int

    def discard(self) -> None:
        self.path.unlink(missing_ok=True)


@dataclass(frozen=True)
class StoredFile:
    sha256: str
    size: int
    path: Path
    created: bool  #: False when equal content was already stored


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class RawStore:
    """The store rooted at ``root`` (created on first use)."""

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root)
        self.raw = self.root / "raw"
        self.tmp = self.root / "tmp"

    def path_for(self, sha256: str) -> Path:
        if len(sha256) != 64 or any(c not in "0123456789abcdef" for c in sha256):
            raise ValueError(f"not a sha256 hex digest: {sha256!r}")
        return self.raw / sha256[:2] / sha256[2:4] / sha256

    def _new_temp(self) -> Path:
        self.tmp.mkdir(parents=True, exist_ok=True)
        return self.tmp / f"upload-{secrets.token_hex(8)}.part"

    async def receive(self, chunks: AsyncIterator[bytes], *, limit: int) -> TempUpload:
        """Write ``chunks`` to a temp file while hashing; :class:`TooLarge` past ``limit``."""
        path = self._new_temp()
        h = hashlib.sha256()
        size = 0
        try:
            with path.open("wb") as f:
                async for chunk in chunks:
                    size += len(chunk)
                    if size > limit:
                        raise TooLarge(f"upload exceeds {limit} bytes")
                    h.update(chunk)
                    f.write(chunk)
                f.flush()
                os.fsync(f.fileno())
        except BaseException:
            path.unlink(missing_ok=True)
            raise
        return TempUpload(path, h.hexdigest(), size)

    def writer(self) -> _TempWriter:
        """A synchronous incremental writer (used by the streaming multipart parser)."""
        return _TempWriter(self._new_temp())

    def commit(self, upload: TempUpload) -> StoredFile:
        """Move ``upload`` into the store (atomic rename); equal content is kept once."""
        dest = self.path_for(upload.sha256)
        if dest.exists():
            upload.discard()
            # fresh mtime: the orphan sweep's grace period protects a file being re-used
            os.utime(dest)
            return StoredFile(upload.sha256, upload.size, dest, created=False)
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(upload.path, dest)
        _fsync_dir(dest.parent)
        return StoredFile(upload.sha256, upload.size, dest, created=True)

    def remove(self, sha256: str) -> None:
        self.path_for(sha256).unlink(missing_ok=True)

    def sweep_orphans(
        self, referenced: Callable[[], set[str]], *, older_than_s: float, now: float | None = None
    ) -> tuple[int, int]:
        """Remove what crashes left behind; returns (temp files, raw files) removed.

        Temp files (``tmp/*.part``) and raw files that no flight references, both untouched
        for ``older_than_s``. An upload in progress writes its temp file continuously, and
        :meth:`commit` refreshes a re-used raw file's mtime, so the grace period protects
        every upload whose transaction is still open. ``referenced()`` (every sha256 a
        flight row names) is called after the candidates are listed.
        """
        cutoff = (time.time() if now is None else now) - older_than_s

        def old(p: Path) -> bool:
            try:
                return p.stat().st_mtime < cutoff
            except FileNotFoundError:
                return False

        temps = (
            [p for p in self.tmp.glob("*") if p.is_file() and old(p)] if self.tmp.exists() else []
        )
        raws = (
            [p for p in self.raw.glob("*/*/*") if p.is_file() and old(p)]
            if self.raw.exists()
            else []
        )
        n_tmp = 0
        for p in temps:
            p.unlink(missing_ok=True)
            n_tmp += 1
        n_raw = 0
        if raws:
            keep = referenced()
            for p in raws:
                if p.name not in keep:
                    p.unlink(missing_ok=True)
                    n_raw += 1
        return n_tmp, n_raw

    def files(self) -> list[Path]:
        """Every file of the store, stored (``raw/``) or temporary (``tmp/``); tests use it.

        Other things under the data dir (the upload history of rejected files) are not the
        store's.
        """
        return sorted(
            p for d in (self.raw, self.tmp) if d.exists() for p in d.rglob("*") if p.is_file()
        )


class _TempWriter:
    def __init__(self, path: Path) -> None:
        self.path = path
        self._f = path.open("wb")
        self._h = hashlib.sha256()
        self.size = 0

    def write(self, data: bytes) -> None:
        self.size += len(data)
        self._h.update(data)
        self._f.write(data)

    def finish(self) -> TempUpload:
        self._f.flush()
        os.fsync(self._f.fileno())
        self._f.close()
        return TempUpload(self.path, self._h.hexdigest(), self.size)

    def abort(self) -> None:
        if not self._f.closed:
            self._f.close()
        self.path.unlink(missing_ok=True)
