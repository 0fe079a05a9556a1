"""Write a format-v1 flight log whose read-back is exact (docs/flightlog-v1.md)."""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ._csv import format_csv, format_rows_bytes
from ._kernels import MAX_CHARS
from .log import FlightLog
from .manifest import manifest_to_dict
from .reader import AIR_COLUMNS, AIR_OPTIONAL, GNSS_COLUMNS, GNSS_SIGMA, IMU_COLUMNS, TRUTH_COLUMNS

#: fixed member timestamp, so equal logs give byte-identical archives (content addressing)
_DATE = (1980, 1, 1, 0, 0, 0)


def _cols(*arrays: np.ndarray) -> np.ndarray:
    parts = [np.asarray(a, dtype=np.float64) for a in arrays]
    parts = [p[:, None] if p.ndim == 1 else p for p in parts]
    n = {p.shape[0] for p in parts}
    if len(n) != 1:
        raise ValueError(f"columns of one member differ in length: {sorted(n)}")
    m = np.hstack(parts)
    if not np.isfinite(m).all():
        raise ValueError("cannot write non-finite values (format v1 forbids NaN and inf)")
    return m


def _tables(log: FlightLog) -> dict[str, bytes | tuple[tuple[str, ...], np.ndarray]]:
    """The archive's members in writing order: manifest bytes, then (header, matrix) tables."""
    m = log.manifest
    doc = manifest_to_dict(m, imu_kind="increments")
    out: dict[str, bytes | tuple[tuple[str, ...], np.ndarray]] = {
        "manifest.json": (json.dumps(doc, indent=2, allow_nan=False) + "\n").encode("utf-8")
    }
    imu = log.imu
    out["imu.csv"] = (tuple(IMU_COLUMNS["increments"]), _cols(imu.t, imu.dv, imu.dtheta))
    g = log.gnss
    if (g.sigma_pos is None) != (g.sigma_vel is None):
        raise ValueError("gnss sigma_pos and sigma_vel come together (all six columns) or not")
    names: tuple[str, ...] = GNSS_COLUMNS
    arrays = [g.t, g.lat_deg, g.lon_deg, g.alt_m, g.v_n]
    if g.sigma_pos is not None and g.sigma_vel is not None:
        names += GNSS_SIGMA
        arrays += [g.sigma_pos, g.sigma_vel]
    out["gnss.csv"] = (names, _cols(*arrays))
    if log.air is not None:
        a = log.air
        names, arrays = AIR_COLUMNS, [a.t, a.baro_alt_m]
        if a.tas_mps is not None:
            names += AIR_OPTIONAL
            arrays.append(a.tas_mps)
        out["air.csv"] = (names, _cols(*arrays))
    if log.truth is not None:
        tr = log.truth
        out["truth.csv"] = (
            TRUTH_COLUMNS,
            _cols(
                tr.t,
                tr.lat_deg,
                tr.lon_deg,
                tr.alt_m,
                tr.v_n,
                tr.euler_deg,
                tr.accel_err,
                tr.gyro_err,
            ),
        )
    return out


def members(log: FlightLog) -> dict[str, bytes]:
    """The archive's members as bytes, in writing order (manifest, imu, gnss, air, truth).

    The IMU is always written in increments form (``imu.kind`` "increments"): increments
    cannot be turned back into the samples of a rate-form file exactly.
    """
    return {
        name: v if isinstance(v, bytes) else format_csv(v[0], v[1])
        for name, v in _tables(log).items()
    }


#: rows formatted per chunk while the previous chunk is deflated (about 1.4 MB of IMU text)
_CHUNK_ROWS = 20_000


def _chunks(tables: dict[str, bytes | tuple[tuple[str, ...], np.ndarray]]):
    """(member name, piece of its bytes) in order; CSV bodies in chunks of ``_CHUNK_ROWS``."""
    for name, v in tables.items():
        if isinstance(v, bytes):
            yield name, v
            continue
        names, matrix = v
        yield name, format_csv(names, matrix[:0])  # the header line
        for start in range(0, matrix.shape[0], _CHUNK_ROWS):
            yield name, format_rows_bytes(matrix[start : start + _CHUNK_ROWS])


def _write_zip(
    fh: BinaryIO,
    tables: dict[str, bytes | tuple[tuple[str, ...], np.ndarray]],
    compress: bool,
    level: int,
) -> None:
    """Stream the members into a ZIP; the next chunk is formatted (numba, GIL released) in a
    worker thread while zlib deflates and CRCs the current one (also without the GIL)."""
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    lvl = level if compress else None
    pieces = _chunks(tables)
    with (
        zipfile.ZipFile(fh, "w", compression=method, compresslevel=lvl) as zf,
        ThreadPoolExecutor(max_workers=1) as pool,
    ):
        current: str | None = None
        dest = None
        nxt = pool.submit(next, pieces, None)
        while True:
            item = nxt.result()
            if item is None:
                break
            nxt = pool.submit(next, pieces, None)
            name, blob = item
            if name != current:
                if dest is not None:
                    dest.close()
                info = zipfile.ZipInfo(name, date_time=_DATE)
                info.compress_type = method
                info._compresslevel = lvl  # type: ignore[attr-defined]  # as writestr sets it
                info.external_attr = 0o644 << 16
                dest = zf.open(info, "w", force_zip64=len(blob) > 0 and _big(tables[name]))
                current = name
            assert dest is not None
            dest.write(blob)
        if dest is not None:
            dest.close()


def _big(v: bytes | tuple[tuple[str, ...], np.ndarray]) -> bool:
    """Whether a member may exceed 2 GiB of text (ZIP64 must then be declared up front)."""
    if isinstance(v, bytes):
        return len(v) > 2**31 - 1
    return v[1].size * MAX_CHARS > 2**31 - 1


def write_flightlog(
    path_or_file: str | Path | BinaryIO,
    log: FlightLog,
    *,
    compress: bool = True,
    compresslevel: int = 1,
) -> None:
    """Write ``log`` as a format-v1 ZIP; :func:`read_flightlog` gives it back exactly.

    Parameters
    ----------
    path_or_file : str, Path or binary file
        A path (written to a temporary file in the same directory, then renamed, so a
        reader never sees half an archive) or an open binary file.
    log : FlightLog
        The log; ``truth.csv`` is written when ``log.truth`` is set, ``air.csv`` when
        ``log.air`` is.
    compress : bool
        Deflate the members (otherwise stored).
    compresslevel : int
        zlib level; 1 is about 5x faster than 6 for 10 % larger archives of IMU text.

    Notes
    -----
    Floats are written as decimal strings that read back to the same float64 (Grisu2 digits,
    as short as CPython ``repr`` for all but about 0.1 % of values), so the round trip is
    exact. CSV text is formatted in chunks in a worker thread while the previous chunk is
    deflated, so writing overlaps formatting and compression on two cores. A log read from
    a rate-form file is written in increments form. Non-finite values raise ``ValueError``.
    """
    blobs = _tables(log)
    if isinstance(path_or_file, str | Path):
        path = Path(path_or_file)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
        try:
            with os.fdopen(fd, "wb") as fh:
                _write_zip(fh, blobs, compress, compresslevel)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    else:
        _write_zip(path_or_file, blobs, compress, compresslevel)
