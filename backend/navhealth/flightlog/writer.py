"""Write a format-v1 flight log whose read-back is exact (docs/flightlog-v1.md)."""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ._csv import format_csv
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


def members(log: FlightLog) -> dict[str, bytes]:
    """The archive's members as bytes, in writing order (manifest, imu, gnss, air, truth).

    The IMU is always written in increments form (``imu.kind`` "increments"): increments
    cannot be turned back into the samples of a rate-form file exactly.
    """
    m = log.manifest
    doc = manifest_to_dict(m, imu_kind="increments")
    out = {"manifest.json": (json.dumps(doc, indent=2, allow_nan=False) + "\n").encode("utf-8")}
    imu = log.imu
    out["imu.csv"] = format_csv(IMU_COLUMNS["increments"], _cols(imu.t, imu.dv, imu.dtheta))
    g = log.gnss
    if (g.sigma_pos is None) != (g.sigma_vel is None):
        raise ValueError("gnss sigma_pos and sigma_vel come together (all six columns) or not")
    names: tuple[str, ...] = GNSS_COLUMNS
    arrays = [g.t, g.lat_deg, g.lon_deg, g.alt_m, g.v_n]
    if g.sigma_pos is not None and g.sigma_vel is not None:
        names += GNSS_SIGMA
        arrays += [g.sigma_pos, g.sigma_vel]
    out["gnss.csv"] = format_csv(names, _cols(*arrays))
    if log.air is not None:
        a = log.air
        names, arrays = AIR_COLUMNS, [a.t, a.baro_alt_m]
        if a.tas_mps is not None:
            names += AIR_OPTIONAL
            arrays.append(a.tas_mps)
        out["air.csv"] = format_csv(names, _cols(*arrays))
    if log.truth is not None:
        tr = log.truth
        out["truth.csv"] = format_csv(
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


def _write_zip(fh: BinaryIO, blobs: dict[str, bytes], compress: bool, level: int) -> None:
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(
        fh, "w", compression=method, compresslevel=level if compress else None
    ) as zf:
        for name, blob in blobs.items():
            info = zipfile.ZipInfo(name, date_time=_DATE)
            info.compress_type = method
            info.external_attr = 0o644 << 16
            zf.writestr(info, blob, compress_type=method, compresslevel=level if compress else None)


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
    Floats are written with the shortest representation that reads back to the same float64
    (CPython ``repr``), so the round trip is exact. A log read from a rate-form file is
    written in increments form. Non-finite values raise ``ValueError``.
    """
    blobs = members(log)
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
