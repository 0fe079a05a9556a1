"""The ``manifest.json`` member: validation into :class:`Manifest` fields, and back to JSON."""

from __future__ import annotations

import json
import math
import re
from datetime import datetime
from typing import Any

from ..sensor_model import parse_model
from ._collect import Collector
from .identifiers import MAX_LENGTH, identifier_problem
from .limits import Limits
from .log import Initial, Manifest

FORMAT = "navhealth.flightlog"
VERSION = 1
MEMBER = "manifest.json"
IMU_KINDS = ("increments", "rates")
#: largest receiver latency accepted in gnss.latency_s [s]
MAX_GNSS_LATENCY_S = 2.0
_START_RE = re.compile(
    r"^(\d{4})-(\d{2})-(\d{2})T(\d{2}):(\d{2}):(\d{2})(?:\.(\d{1,9}))?(Z|\+00:00)$"
)
_KNOWN = {
    "": {
        "format",
        "version",
        "tail",
        "flight_id",
        "start_utc",
        "aircraft_type",
        "imu",
        "gnss",
        "initial",
        "sensor_model",
        "height_reference",
    },
    "imu": {"serial", "kind", "frame", "rate_hz"},
    "gnss": {"serial", "rate_hz", "lever_arm_m", "latency_s"},
    "initial": {
        "lat_deg",
        "lon_deg",
        "alt_m",
        "vn",
        "ve",
        "vd",
        "roll_deg",
        "pitch_deg",
        "heading_deg",
    },
}
_MISSING = object()


class _Checker:
    def __init__(self, out: Collector) -> None:
        self.out = out

    def bad(self, key: str, message: str) -> None:
        self.out.add(MEMBER, message, column=key or None)

    def get(self, obj: dict[str, Any], key: str, path: str, required: bool) -> Any:
        value = obj.get(key, _MISSING)
        if value is _MISSING and required:
            self.bad(path, "required key is missing")
        return value

    def string(self, obj: dict[str, Any], key: str, path: str, required: bool) -> str | None:
        value = self.get(obj, key, path, required)
        if value is _MISSING or (value is None and not required):
            return None
        if not isinstance(value, str):
            self.bad(path, f"must be a string, got {_type(value)}")
            return None
        if required and not value.strip():
            self.bad(path, "must not be empty")
            return None
        why = identifier_problem(path, value) if path in MAX_LENGTH else None
        if why is not None:
            self.bad(path, why)
            return None
        return value

    def number(
        self,
        obj: dict[str, Any],
        key: str,
        path: str,
        required: bool,
        lo: float = -math.inf,
        hi: float = math.inf,
        positive: bool = False,
    ) -> float | None:
        value = self.get(obj, key, path, required)
        if value is _MISSING or (value is None and not required):
            return None
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.bad(path, f"must be a number, got {_type(value)}")
            return None
        x = float(value)
        if not math.isfinite(x):
            self.bad(path, f"must be finite, got {x!r}")
        elif positive and x <= 0:
            self.bad(path, f"must be positive, got {value!r}")
        elif not lo <= x <= hi:
            self.bad(path, f"{value!r} is outside the plausible range [{lo:g}, {hi:g}]")
        else:
            return x
        return None

    def section(self, obj: dict[str, Any], key: str, required: bool) -> dict[str, Any] | None:
        value = self.get(obj, key, key, required)
        if value is _MISSING or (value is None and not required):
            return None
        if not isinstance(value, dict):
            self.bad(key, f"must be an object, got {_type(value)}")
            return None
        return value


def _type(value: Any) -> str:
    if value is None:
        return "null"
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "an object",
    }.get(type(value), type(value).__name__)


def _loads(blob: bytes, out: Collector) -> Any:
    dup: list[str] = []
    consts: list[str] = []

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        obj: dict[str, Any] = {}
        for k, v in items:
            if k in obj:
                dup.append(k)
            obj[k] = v
        return obj

    def constant(name: str) -> None:
        consts.append(name)
        return None

    try:
        text = blob.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        out.add(MEMBER, f"not UTF-8 text ({exc.reason} at byte {exc.start})")
        return _MISSING
    try:
        doc = json.loads(text, object_pairs_hook=pairs, parse_constant=constant)
    except json.JSONDecodeError as exc:
        out.add(MEMBER, f"not valid JSON: {exc.msg} (column {exc.colno})", line=exc.lineno)
        return _MISSING
    except RecursionError:
        out.add(MEMBER, "not valid JSON: nested too deeply")
        return _MISSING
    for k in dict.fromkeys(dup):
        out.add(MEMBER, "duplicate key", column=k)
    for c in dict.fromkeys(consts):
        out.add(MEMBER, f"{c} is not valid JSON (numbers must be finite)")
    return doc


def _check_start(value: str | None, ck: _Checker) -> None:
    if value is None:
        return
    m = _START_RE.match(value)
    if m is None:
        ck.bad(
            "start_utc",
            f"{value!r} is not an ISO 8601 UTC time like "
            "'2026-12-01T08:00:00Z' (Z or +00:00 required)",
        )
        return
    y, mo, d, h, mi, s = (int(g) for g in m.groups()[:6])
    try:
        datetime(y, mo, d, h, mi, s)
    except ValueError as exc:
        ck.bad("start_utc", f"{value!r} is not a valid date and time ({exc})")


def parse_manifest(
    blob: bytes, limits: Limits, out: Collector
) -> tuple[dict[str, Any] | None, str | None]:
    """Validate the manifest into :class:`Manifest` keyword arguments (``None`` on a problem).

    Also returns ``imu.kind`` when it is valid, so ``imu.csv`` can be checked even when other
    keys are wrong. ``imu_rate_hz`` is ``None`` when the manifest omits it (the reader infers
    it). When the format or version is wrong nothing else is checked.
    """
    before = len(out)
    doc = _loads(blob, out)
    if doc is _MISSING:
        return None, None
    ck = _Checker(out)
    if not isinstance(doc, dict):
        ck.bad("", f"the manifest must be a JSON object, got {_type(doc)}")
        return None, None
    fmt = ck.get(doc, "format", "format", True)
    if fmt is not _MISSING and fmt != FORMAT:
        ck.bad("format", f"unknown format {fmt!r} (expected {FORMAT!r})")
    ver = ck.get(doc, "version", "version", True)
    if ver is not _MISSING and (isinstance(ver, bool) or not isinstance(ver, int)):
        ck.bad("version", f"must be the integer {VERSION}, got {_type(ver)} {ver!r}")
    elif ver is not _MISSING and ver != VERSION:
        ck.bad("version", f"unsupported version {ver!r} (this reader reads version {VERSION})")
    if len(out) > before:
        return None, None

    tail = ck.string(doc, "tail", "tail", True)
    flight_id = ck.string(doc, "flight_id", "flight_id", True)
    start = ck.string(doc, "start_utc", "start_utc", True)
    _check_start(start, ck)
    aircraft = ck.string(doc, "aircraft_type", "aircraft_type", False)
    height_ref = ck.string(doc, "height_reference", "height_reference", False)
    if height_ref is not None and height_ref != "ellipsoid":
        ck.bad(
            "height_reference",
            f"{height_ref!r} is not supported (v1 altitudes are WGS-84 ellipsoidal: 'ellipsoid')",
        )

    imu = ck.section(doc, "imu", True) or {}
    kind = ck.string(imu, "kind", "imu.kind", True) if "imu" in doc else None
    if kind is not None and kind not in IMU_KINDS:
        ck.bad("imu.kind", f"unknown IMU kind {kind!r} (expected one of {', '.join(IMU_KINDS)})")
        kind = None
    frame = ck.string(imu, "frame", "imu.frame", False)
    if frame is not None and frame != "FRD":
        ck.bad("imu.frame", f"unsupported frame {frame!r} (v1 supports 'FRD')")
    imu_rate = ck.number(imu, "rate_hz", "imu.rate_hz", False, positive=True)
    imu_serial = ck.string(imu, "serial", "imu.serial", False)

    gnss = ck.section(doc, "gnss", False) or {}
    gnss_serial = ck.string(gnss, "serial", "gnss.serial", False)
    gnss_rate = ck.number(gnss, "rate_hz", "gnss.rate_hz", False, positive=True)
    lever: tuple[float, float, float] = (0.0, 0.0, 0.0)
    arm = gnss.get("lever_arm_m", _MISSING)
    if arm is not _MISSING:
        if (
            not isinstance(arm, list)
            or len(arm) != 3
            or any(isinstance(a, bool) or not isinstance(a, int | float) for a in arm)
            or not all(math.isfinite(a) and abs(a) <= 100.0 for a in arm)
        ):
            ck.bad(
                "gnss.lever_arm_m", f"must be a list of 3 finite numbers within ±100 m, got {arm!r}"
            )
        else:
            lever = (float(arm[0]), float(arm[1]), float(arm[2]))

    # receiver latency: the fixes are stamped latency_s after their time of validity
    latency = ck.number(gnss, "latency_s", "gnss.latency_s", False, 0.0, MAX_GNSS_LATENCY_S)

    ini = ck.section(doc, "initial", True) or {}
    req = "initial" in doc
    lat = ck.number(ini, "lat_deg", "initial.lat_deg", req, -90.0, 90.0)
    lon = ck.number(ini, "lon_deg", "initial.lon_deg", req, -180.0, 180.0)
    alt = ck.number(ini, "alt_m", "initial.alt_m", req, limits.min_alt_m, limits.max_alt_m)
    vs = limits.max_speed_mps
    vel = [ck.number(ini, k, f"initial.{k}", False, -vs, vs) for k in ("vn", "ve", "vd")]
    att_keys = ("roll_deg", "pitch_deg", "heading_deg")
    att_range = ((-180.0, 180.0), (-90.0, 90.0), (-360.0, 360.0))
    att = [
        ck.number(ini, k, f"initial.{k}", False, lo, hi)
        for k, (lo, hi) in zip(att_keys, att_range, strict=True)
    ]
    given = [k for k in att_keys if ini.get(k) is not None]
    if given and len(given) != 3:
        missing = [k for k in att_keys if k not in given]
        ck.bad(
            f"initial.{missing[0]}",
            "initial attitude needs roll_deg, pitch_deg and "
            f"heading_deg together (missing {', '.join(missing)})",
        )

    model = doc.get("sensor_model")
    if model is not None:
        if not isinstance(model, dict):
            ck.bad("sensor_model", f"must be an object, got {_type(model)}")
        else:
            try:
                parse_model(model, where="sensor_model")
            except ValueError as exc:
                ck.bad("sensor_model", str(exc).removeprefix("sensor_model: "))

    extra: dict[str, Any] = {k: v for k, v in doc.items() if k not in _KNOWN[""]}
    for section, obj in (("imu", imu), ("gnss", gnss), ("initial", ini)):
        unknown = {k: v for k, v in obj.items() if k not in _KNOWN[section]}
        if unknown:
            extra[section] = unknown

    if len(out) > before:
        return None, kind
    assert tail is not None and flight_id is not None and start is not None and kind is not None
    assert lat is not None and lon is not None and alt is not None
    initial = Initial(
        lat_deg=lat,
        lon_deg=lon,
        alt_m=alt,
        vn=vel[0] or 0.0,
        ve=vel[1] or 0.0,
        vd=vel[2] or 0.0,
        roll_deg=att[0],
        pitch_deg=att[1],
        heading_deg=att[2],
    )
    kwargs = dict(
        tail=tail,
        flight_id=flight_id,
        start_utc=start,
        imu_kind=kind,
        imu_rate_hz=imu_rate,
        initial=initial,
        imu_serial=imu_serial,
        imu_frame=frame or "FRD",
        gnss_serial=gnss_serial,
        gnss_rate_hz=gnss_rate,
        lever_arm_m=lever,
        gnss_latency_s=latency or 0.0,
        aircraft_type=aircraft,
        sensor_model=model,
        height_reference=height_ref or "ellipsoid",
        extra=extra,
    )
    return kwargs, kind


def manifest_to_dict(m: Manifest, *, imu_kind: str = "increments") -> dict[str, Any]:
    """The manifest as JSON-ready dict (format v1); ``extra`` keys are merged back."""
    extra = dict(m.extra)
    imu: dict[str, Any] = {}
    if m.imu_serial is not None:
        imu["serial"] = m.imu_serial
    imu.update(kind=imu_kind, frame=m.imu_frame, rate_hz=float(m.imu_rate_hz))
    gnss: dict[str, Any] = {}
    if m.gnss_serial is not None:
        gnss["serial"] = m.gnss_serial
    if m.gnss_rate_hz is not None:
        gnss["rate_hz"] = float(m.gnss_rate_hz)
    gnss["lever_arm_m"] = [float(a) for a in m.lever_arm_m]
    if m.gnss_latency_s:
        gnss["latency_s"] = float(m.gnss_latency_s)
    i = m.initial
    initial: dict[str, Any] = {
        "lat_deg": float(i.lat_deg),
        "lon_deg": float(i.lon_deg),
        "alt_m": float(i.alt_m),
        "vn": float(i.vn),
        "ve": float(i.ve),
        "vd": float(i.vd),
    }
    for k in ("roll_deg", "pitch_deg", "heading_deg"):
        v = getattr(i, k)
        if v is not None:
            initial[k] = float(v)
    for name, section in (("imu", imu), ("gnss", gnss), ("initial", initial)):
        more = extra.pop(name, None)
        if isinstance(more, dict):
            section.update({k: v for k, v in more.items() if k not in section})
    doc: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "tail": m.tail,
        "flight_id": m.flight_id,
        "start_utc": m.start_utc,
    }
    if m.aircraft_type is not None:
        doc["aircraft_type"] = m.aircraft_type
    doc.update(imu=imu, gnss=gnss, initial=initial)
    if m.sensor_model is not None:
        doc["sensor_model"] = m.sensor_model
    doc["height_reference"] = m.height_reference
    for k, v in extra.items():
        doc.setdefault(k, v)
    return doc
