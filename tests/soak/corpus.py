"""The damaged-log corpus of issue 16 deliver 1 (>= 200 cases), generated, deterministic.

Bases: a simulated flight in format v1 (600 s, 50 Hz IMU), a real DataFlash log, a real
ULog and the real rtklibexplorer RTKLIB drive set from ``../shared/data`` (skipped with a
note when absent), a KF-GINS text set written to the documented layout
(``tests/flightlog/test_readers_kfgins.py``). Damage: the bombs of
:mod:`tests.reliability.bombs` (every ZIP format, directory walks, understated sizes,
near-limit honest members), truncation, bit flips, zeroed blocks, prepended garbage,
doubled files, NaN/inf, time reversal, member path names, long/NUL/``/``/control-character
manifest fields, broken manifests, mislabeled formats and unit mismatches (accelerometer
in g, gyro in deg/s).
"""

from __future__ import annotations

import dataclasses
import json
import random
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tests.reliability import bombs

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent.parent / "shared" / "data"  # /work/shared/data beside the checkouts
if not DATA.is_dir():
    DATA = Path("/work/shared/data")
DATAFLASH = "ardupilot-erlerobot-logs/pxf/copter/10-11-2014/105.BIN"
ULOG = "px4-ulog-rs/tests/fixtures/esc_status_log.ulg"
RTKLIB = "rtklibexplorer-gnss-imu/data/drive_0708"
MIB = 1 << 20


@dataclass
class Case:
    """One damaged log: ``name`` is the upload's file name; ``fields`` extra form fields
    (API only); ``expect`` an outcome the issue prescribes (``"422"``), else ``None``."""

    key: str
    kind: str
    name: str
    data: bytes
    fields: dict[str, str] = field(default_factory=dict)
    expect: str | None = None


def _zip(members: dict[str, bytes], method: int = zipfile.ZIP_DEFLATED) -> bytes:
    import io

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=method, compresslevel=1) as zf:
        for name, blob in members.items():
            zf.writestr(zipfile.ZipInfo(name, (2026, 12, 1, 0, 0, 0)), blob, compress_type=method)
    return buf.getvalue()


def _members(blob: bytes) -> dict[str, bytes]:
    import io

    with zipfile.ZipFile(io.BytesIO(blob)) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def _write_v1(log) -> bytes:
    from navhealth.flightlog import write_flightlog

    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "f.zip"
        write_flightlog(p, log)
        return p.read_bytes()


def simulated(seed: int = 3, imu_hz: float = 50.0, tail: str = "DMG-1"):
    from navhealth.simulation import simulate_flight

    return simulate_flight(
        duration_s=600.0,
        seed=seed,
        imu_hz=imu_hz,
        gnss_hz=5.0,
        tail=tail,
        flight_id=f"{tail}-{seed}",
        imu_serial=f"IMU-{tail}",
    )


def _kfgins() -> bytes:
    sys.path.insert(0, str(ROOT / "tests" / "flightlog"))
    from tests.flightlog.test_readers_kfgins import _files

    imu, gnss, truth = _files()
    return _zip({"a.txt": gnss.encode(), "b.txt": imu.encode(), "c.txt": truth.encode()})


def _rtklib() -> bytes | None:
    """The rtklibexplorer drive set zipped with opaque member names, as the reader tests do
    (``tests/flightlog/_realdata.rtklib_zip``); ``None`` when the real data is absent."""
    base = DATA / RTKLIB
    names = ("imu_1934.csv", "gnss_1934_sf.pos", "imu_1934.csv.tag")
    if not all((base / n).is_file() for n in names):
        return None
    members = {f"m{k}": (base / n).read_bytes() for k, n in enumerate(names, 1)}
    members["m4"] = json.dumps(
        {"imu_rotation_deg": [180, 0, 180], "lever_arm_m": [0, 0.05, 0]}
    ).encode()
    return _zip(members)


def _flip(blob: bytes, n: int, seed: int) -> bytes:
    rng = random.Random(seed)
    b = bytearray(blob)
    for _ in range(n):
        j = rng.randrange(len(b))
        b[j] ^= 1 << rng.randrange(8)
    return bytes(b)


def _generic(fmt: str, blob: bytes, ext: str) -> list[Case]:
    """Byte-level damage of any format: truncation, bit flips, zeroed block, garbage."""
    out = []
    for frac in (0.0005, 0.01, 0.1, 0.5, 0.9, 0.999):
        out.append(
            Case(
                f"{fmt}/truncated-{frac}",
                "truncation",
                f"t{ext}",
                blob[: max(1, int(len(blob) * frac))],
            )
        )
    for n in (1, 16, 256, 4096):
        for seed in (1, 2, 3):
            out.append(
                Case(f"{fmt}/bitflip-{n}-s{seed}", "bit flips", f"f{ext}", _flip(blob, n, seed))
            )
    mid = len(blob) // 2
    out.append(
        Case(
            f"{fmt}/zeroed-4k",
            "bit flips",
            f"z{ext}",
            blob[:mid] + bytes(4096) + blob[mid + 4096 :],
        )
    )
    rng = random.Random(7)
    out.append(Case(f"{fmt}/garbage-prefix", "bit flips", f"g{ext}", rng.randbytes(512) + blob))
    out.append(Case(f"{fmt}/doubled", "truncation", f"d{ext}", blob + blob))
    for other in (".BIN", ".ulg", ".zip"):
        if other != ext:
            out.append(Case(f"{fmt}/named-{other}", "mislabeled format", f"m{other}", blob))
    return out


def _csv_edit(text: bytes, fn) -> bytes:
    lines = text.decode().splitlines()
    return ("\n".join(fn(lines)) + "\n").encode()


def _set(row: int, col: int, value: str):
    def fn(lines: list[str]) -> list[str]:
        cells = lines[row].split(",")
        cells[col] = value
        lines[row] = ",".join(cells)
        return lines

    return fn


def _v1_content(base: bytes) -> list[Case]:
    """v1 damage that keeps a valid ZIP: values, times, member names, manifest fields."""
    m = _members(base)
    man = json.loads(m["manifest.json"])
    out: list[Case] = []

    def add(key: str, kind: str, members: dict[str, bytes], **kw) -> None:
        out.append(
            Case(f"v1/{key}", kind, f"{key.replace('/', '_')[:40]}.zip", _zip(members), **kw)
        )

    def with_csv(member: str, fn) -> dict[str, bytes]:
        return {**m, member: _csv_edit(m[member], fn)}

    for value in ("nan", "NaN", "inf", "-inf", "1e999", "", "abc", "0x10"):
        add(f"imu-dvx-{value or 'empty'}", "NaN/inf", with_csv("imu.csv", _set(10, 1, value)))
    add("imu-t-nan", "NaN/inf", with_csv("imu.csv", _set(100, 0, "nan")))
    add("gnss-lat-nan", "NaN/inf", with_csv("gnss.csv", _set(5, 1, "nan")))
    add("gnss-alt-inf", "NaN/inf", with_csv("gnss.csv", _set(5, 3, "inf")))
    add(
        "imu-all-nan",
        "NaN/inf",
        with_csv("imu.csv", lambda ls: [ls[0]] + [",".join(["nan"] * 7)] * (len(ls) - 1)),
    )
    add("imu-reversed", "time reversal", with_csv("imu.csv", lambda ls: [ls[0], *ls[:0:-1]]))
    add("gnss-reversed", "time reversal", with_csv("gnss.csv", lambda ls: [ls[0], *ls[:0:-1]]))
    add(
        "imu-swap-rows",
        "time reversal",
        with_csv("imu.csv", lambda ls: ls[:500] + [ls[501], ls[500]] + ls[502:]),
    )
    add(
        "imu-dup-times",
        "time reversal",
        with_csv("imu.csv", lambda ls: ls[:500] + [ls[500]] * 50 + ls[501:]),
    )
    add(
        "imu-jump-back",
        "time reversal",
        with_csv("imu.csv", _set(len(m["imu.csv"].splitlines()) // 2, 0, "-100")),
    )
    add("imu-header-only", "truncation", {**m, "imu.csv": b"t,dvx,dvy,dvz,dthx,dthy,dthz\n"})
    add("gnss-empty", "truncation", {**m, "gnss.csv": b""})
    add(
        "imu-missing-column",
        "truncation",
        with_csv("imu.csv", lambda ls: [",".join(x.split(",")[:6]) for x in ls]),
    )
    for name in (
        "../imu.csv",
        "/abs/imu.csv",
        "dir/imu.csv",
        "..\\..\\imu.csv",
        "x" * 300 + ".csv",
        "imu.csv/",
    ):
        members = {k: v for k, v in m.items() if k != "imu.csv"}
        members[name] = m["imu.csv"]
        add(f"member-name-{name[:12]}-{len(name)}", "path names", members)
    add("extra-member-traversal", "path names", {**m, "../../etc/passwd": b"root:x:0:0\n"})

    def manifest(key: str, kind: str, **changes) -> None:
        doc = json.loads(json.dumps(man))
        for path, value in changes.items():
            node = doc
            *parents, last = path.split("__")
            for p in parents:
                node = node[p]
            if value is KeyError:
                node.pop(last, None)
            else:
                node[last] = value
        add(key, kind, {**m, "manifest.json": json.dumps(doc).encode()})

    fields = "long/NUL/'/' fields"
    manifest("tail-65", fields, tail="T" * 65)
    manifest("tail-100k", fields, tail="T" * 100_000)
    manifest("tail-nul", fields, tail="T-\x00-1")
    manifest("tail-slash", fields, tail="T/1")
    manifest("tail-dotdot", fields, tail="../..")
    manifest("tail-empty", fields, tail="")
    manifest("tail-number", fields, tail=5)
    manifest("tail-null", fields, tail=None)
    manifest("tail-escape", fields, tail="T\x1b[31m")
    manifest("tail-rtl", fields, tail="T\u202e1")
    manifest("tail-surrogate", fields, tail="T\ud800")
    manifest("flight-id-129", fields, flight_id="F" * 129)
    manifest("flight-id-nul", fields, flight_id="F\x00")
    manifest("flight-id-slash", fields, flight_id="a/b/../c")
    manifest("imu-serial-101", fields, imu__serial="S" * 101)
    manifest("imu-serial-nul", fields, imu__serial="S\x00")
    manifest("gnss-serial-101", fields, gnss__serial="G" * 101)
    manifest("aircraft-type-101", fields, aircraft_type="A" * 101)
    broken = "broken manifest"
    manifest("version-2", broken, version=2)
    manifest("format-other", "mislabeled format", format="px4.ulog")
    manifest("rate-negative", broken, imu__rate_hz=-100.0)
    manifest("rate-zero", broken, imu__rate_hz=0)
    manifest("rate-text", broken, imu__rate_hz="fast")
    manifest("rate-huge", broken, imu__rate_hz=1e300)
    manifest("start-yesterday", broken, start_utc="yesterday")
    manifest("start-year-99999", broken, start_utc="99999-01-01T00:00:00Z")
    manifest("lat-200", broken, initial__lat_deg=200.0)
    manifest("no-imu", broken, imu=KeyError)
    manifest("no-tail", broken, tail=KeyError)
    add("manifest-not-json", broken, {**m, "manifest.json": b"{not json"})
    add("manifest-deep", broken, {**m, "manifest.json": b"[" * 100_000 + b"]" * 100_000})
    add("manifest-list", broken, {**m, "manifest.json": b"[1, 2, 3]"})
    add(
        "manifest-utf16",
        broken,
        {**m, "manifest.json": m["manifest.json"].decode().encode("utf-16")},
    )
    add("manifest-missing", broken, {k: v for k, v in m.items() if k != "manifest.json"})
    add(
        "manifest-1e999",
        broken,
        {**m, "manifest.json": m["manifest.json"].replace(b'"version": 1', b'"version": 1e999')},
    )
    return out


def _unit_cases(log) -> list[Case]:
    """The simulated flight with its IMU in g or deg/s: the log's own gravity and earth-rate
    magnitudes prove it, so the issue prescribes 422."""
    out = []
    for key, accel, gyro in (
        ("accel-in-g", 1 / 9.80665, 1.0),
        ("gyro-in-deg-per-s", 1.0, float(np.degrees(1.0))),
        ("both", 1 / 9.80665, float(np.degrees(1.0))),
    ):
        imu = dataclasses.replace(log.imu, dv=log.imu.dv * accel, dtheta=log.imu.dtheta * gyro)
        blob = _write_v1(dataclasses.replace(log, imu=imu))
        out.append(Case(f"units/{key}", "unit mismatch", f"{key}.zip", blob, expect="422"))
    return out


def _bombs(v1: bytes, max_upload_bytes: int) -> list[Case]:
    expanded = 8 * max_upload_bytes  # limits.for_upload: 8 x the upload limit
    m = _members(v1)
    b = "bomb"
    out = [
        Case("bomb/rtklib-32MiB", b, "r.zip", bombs.rtklib_bomb(32 * MIB)),
        Case("bomb/kfgins-32MiB", b, "k.zip", bombs.kfgins_bomb(32 * MIB)),
        Case(
            "bomb/v1-imu-32MiB",
            b,
            "v.zip",
            bombs.v1_bomb("imu.csv", bombs.repeat(b"t\n", b"0,0,0\n", 32 * MIB)),
        ),
        Case(
            "bomb/v1-gnss-32MiB",
            b,
            "v.zip",
            bombs.v1_bomb("gnss.csv", bombs.repeat(b"t\n", b"0,0,0\n", 32 * MIB)),
        ),
        Case(
            "bomb/v1-manifest-32MiB",
            b,
            "v.zip",
            bombs.v1_bomb("manifest.json", b"{" + b" " * (32 * MIB) + b"}"),
        ),
        Case("bomb/empty-members-100000", b, "e.zip", bombs.many_empty_members(100_000)),
        Case("bomb/empty-members-17", b, "e.zip", bombs.many_empty_members(17)),
        Case(
            "bomb/rtklib-understated",
            b,
            "r.zip",
            bombs.understate_size(bombs.rtklib_bomb(16 * MIB), b"imu.csv", 1000),
        ),
        Case(
            "bomb/v1-understated",
            b,
            "v.zip",
            bombs.understate_size(
                bombs.v1_bomb("imu.csv", bombs.repeat(b"t\n", b"0,0,0\n", 16 * MIB)),
                b"imu.csv",
                1000,
            ),
        ),
        Case(
            "bomb/zip-in-zip",
            b,
            "z.zip",
            bombs.zip_of(
                {"inner.zip": bombs.rtklib_bomb(32 * MIB), "manifest.json": m["manifest.json"]}
            ),
        ),
        Case(
            "bomb/kfgins-digits-4MiB",
            b,
            "k.zip",
            bombs.zip_of({"imu.txt": bombs.digits(4 * MIB), "gnss.txt": bombs.KF_GNSS}),
        ),
        Case("bomb/dataflash-like-zeros", b, "z.BIN", bytes(max_upload_bytes - 1)),
    ]
    near = "near-limit v1"
    for frac in (0.9, 1.05):
        size = int(expanded * frac)
        out.append(
            Case(
                f"near/v1-imu-{frac}x-expanded-limit",
                near,
                "n.zip",
                bombs.v1_bomb(
                    "imu.csv", b"t,dvx,dvy,dvz,dthx,dthy,dthz\n" + bombs.low_entropy(size)
                ),
            )
        )
    out.append(Case("near/v1-valid-stored", near, "s.zip", _zip(m, zipfile.ZIP_STORED)))
    rng = random.Random(5)
    out.append(
        Case("near/junk-at-upload-limit", near, "j.zip", rng.randbytes(max_upload_bytes - 4096))
    )
    out.append(
        Case("near/junk-over-upload-limit", near, "j.zip", rng.randbytes(max_upload_bytes + 4096))
    )
    return out


def _mislabeled(v1: bytes, dataflash: bytes | None, kfgins: bytes) -> list[Case]:
    k = "mislabeled format"
    m = _members(v1)
    out = [
        Case(
            "mis/kfgins-with-v1-manifest",
            k,
            "x.zip",
            _zip({**_members(kfgins), "manifest.json": m["manifest.json"]}),
        ),
        Case(
            "mis/v1-csv-swapped",
            k,
            "x.zip",
            _zip({**m, "imu.csv": m["gnss.csv"], "gnss.csv": m["imu.csv"]}),
        ),
        Case("mis/text-file", k, "x.BIN", b"hello, I am not a flight log\n" * 100),
        Case("mis/empty", k, "x.zip", b""),
        Case("mis/json", k, "x.ulg", m["manifest.json"]),
    ]
    if dataflash is not None:
        out.append(
            Case(
                "mis/dataflash-in-zip-as-imu",
                k,
                "x.zip",
                _zip({**m, "imu.csv": dataflash[:200_000]}),
            )
        )
        out.append(Case("mis/dataflash-zipped", k, "x.zip", _zip({"log.BIN": dataflash})))
    return out


def _field_cases(v1: bytes) -> list[Case]:
    """Upload form fields overriding the manifest (API only; the reader gets them as
    ``read_any`` keyword arguments)."""
    f = "long/NUL/'/' fields"
    return [
        Case(f"fields/{i}-{k}", f, "v.zip", v1, fields={k: v})
        for i, (k, v) in enumerate(
            (
                ("tail", "T" * 1000),
                ("tail", "T\x00"),
                ("tail", "A/B"),
                ("flight_id", "F" * 500),
                ("flight_id", "F\x00x"),
                ("start_utc", "not a date"),
                ("model", "{broken"),
                ("model", "no-such-preset"),
            )
        )
    ]


def build(max_upload_bytes: int) -> tuple[list[Case], list[str]]:
    """The corpus and notes on what is absent (real logs not on this machine)."""
    notes = []
    log = simulated()
    v1 = _write_v1(log)
    kfgins = _kfgins()
    bases: dict[str, tuple[bytes, str]] = {
        "v1": (v1, ".zip"),
        "kfgins": (kfgins, ".zip"),
    }
    rtklib = _rtklib()
    if rtklib is None:
        notes.append(f"{RTKLIB} absent: no RTKLIB base log")
    else:
        bases["rtklib"] = (rtklib, ".zip")
    dataflash = None
    for fmt, rel, ext in (("dataflash", DATAFLASH, ".BIN"), ("ulog", ULOG, ".ulg")):
        p = DATA / rel
        if p.is_file():
            bases[fmt] = (p.read_bytes(), ext)
            if fmt == "dataflash":
                dataflash = bases[fmt][0]
        else:
            notes.append(f"{rel} absent: no {fmt} base log")
    cases: list[Case] = []
    for fmt, (blob, ext) in bases.items():
        cases.append(Case(f"{fmt}/intact", "control (intact)", f"ok{ext}", blob))
        cases += _generic(fmt, blob, ext)
    cases += _v1_content(v1)
    cases += _unit_cases(log)
    cases += _bombs(v1, max_upload_bytes)
    cases += _mislabeled(v1, dataflash, kfgins)
    cases += _field_cases(v1)
    keys = [c.key for c in cases]
    assert len(set(keys)) == len(keys), "corpus keys must be unique"
    return cases, notes
