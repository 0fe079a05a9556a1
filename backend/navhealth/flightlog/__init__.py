"""Flight-log format v1 (``navhealth.flightlog``, docs/flightlog-v1.md).

A v1 log is a ZIP of ``manifest.json``, ``imu.csv``, ``gnss.csv`` and optionally ``air.csv``
and ``truth.csv``. :func:`read_flightlog` validates everything and returns a
:class:`FlightLog` or raises one :class:`FlightLogError` listing every :class:`Problem` with
its member, line and column; :func:`write_flightlog` writes a log whose read-back is exact.
:func:`read_any` recognises other formats (KF-GINS, ULog, DataFlash, RTKLIB sets) and maps
them onto the same :class:`FlightLog`.
"""

from .detect import READERS, detect_format, read_any
from .errors import FlightLogError, Problem
from .limits import DEFAULT_LIMITS, Limits
from .log import AirData, FlightLog, GnssData, ImuData, Initial, Manifest, Truth
from .manifest import FORMAT, VERSION
from .reader import read_flightlog
from .summary import summarize
from .writer import write_flightlog

__all__ = [
    "DEFAULT_LIMITS",
    "READERS",
    "FORMAT",
    "VERSION",
    "AirData",
    "FlightLog",
    "FlightLogError",
    "GnssData",
    "ImuData",
    "Initial",
    "Limits",
    "Manifest",
    "Problem",
    "Truth",
    "detect_format",
    "read_any",
    "read_flightlog",
    "summarize",
    "write_flightlog",
]
