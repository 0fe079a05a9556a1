"""The writer's float formatter (Grisu2 kernel) against CPython repr and the parser."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest
from factories import make_log

from navhealth.flightlog import write_flightlog
from navhealth.flightlog._csv import format_rows_bytes
from navhealth.flightlog.writer import members


def _texts(x: np.ndarray) -> list[str]:
    return format_rows_bytes(x.reshape(-1, 1)).decode("ascii").split("\n")[:-1]


def _sig_digits(s: str) -> int:
    mant = s.lstrip("-").split("e")[0].replace(".", "").lstrip("0")
    return len(mant.rstrip("0")) or 1


def test_layout_matches_repr_on_edge_values():
    vals = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
            0.1, 1 / 3, 1e22, 1e16, 1e15, 9999999999999998.0, 1e-4, 1e-5, 1.5e-5, 123456.0,
            0.5, 100.0, -2.5e100, 1e300, 2.0**-1023, 9007199254740993.0, 4.35, 2.0**63]  # fmt: skip
    assert _texts(np.array(vals)) == [repr(v) for v in vals]


def test_random_values_read_back_exactly_and_are_rarely_longer_than_repr():
    rng = np.random.default_rng(5)
    bits = rng.integers(0, 2**64, size=100_000, dtype=np.uint64)
    x = bits.view(np.float64)
    x = np.concatenate([x[np.isfinite(x)], rng.standard_normal(50_000) * 1e-3])
    texts = _texts(x)
    back = np.array([float(s) for s in texts])  # CPython's correctly rounded parser
    assert back.tobytes() == x.tobytes()
    ref = [repr(float(v)) for v in x]
    differ = [(s, r) for s, r in zip(texts, ref, strict=True) if s != r]
    # repr is the shortest (and closest) string; Grisu2 may pick another valid last digit or,
    # rarely, give up to 17 digits where fewer suffice
    assert all(_sig_digits(r) <= _sig_digits(s) <= 17 for s, r in differ), differ[:5]
    assert len(differ) < 0.005 * x.size  # Grisu2 is shortest for ~99.9 % of values


def test_non_finite_refused():
    with pytest.raises(ValueError, match="non-finite"):
        format_rows_bytes(np.array([[1.0, np.inf]]))


def test_streamed_archive_members_equal_the_formatted_members(monkeypatch):
    import navhealth.flightlog.writer as writer

    monkeypatch.setattr(writer, "_CHUNK_ROWS", 7)  # many chunks, a ragged last one
    log = make_log(duration_s=3.0, seed=2, air=True, truth=True)
    buf = io.BytesIO()
    write_flightlog(buf, log)
    with zipfile.ZipFile(io.BytesIO(buf.getvalue())) as zf:
        got = {n: zf.read(n) for n in zf.namelist()}
        assert [i.compress_type for i in zf.infolist()] == [zipfile.ZIP_DEFLATED] * len(got)
    assert got == members(log)


def _hard_decimals(rng: np.random.Generator, n: int) -> list[str]:
    """Decimal strings a parser can round wrong: long mantissas (17-40 digits, beyond any fast
    path), values next to the halfway point between two doubles, subnormals, huge exponents."""
    out = []
    for _ in range(n):
        k = int(rng.integers(17, 41))
        digits = "".join(str(int(d)) for d in rng.integers(0, 10, size=k))
        exp = int(rng.integers(-330, 300))
        out.append(f"{'-' if rng.random() < 0.5 else ''}{digits[0]}.{digits[1:]}e{exp}")
    x = rng.standard_normal(n // 2) * 10.0 ** rng.integers(-20, 20, size=n // 2)
    nxt = np.nextafter(x, np.inf)
    # the exact midpoint of two neighbouring doubles, plus and minus a hair (Python's Decimal)
    from decimal import Decimal, getcontext

    getcontext().prec = 60
    for a, b in zip(x, nxt, strict=True):
        mid = (Decimal(float(a)) + Decimal(float(b))) / 2
        out += [str(mid), str(mid.next_plus()), str(mid.next_minus())]
    return out


def test_fast_parser_rounds_like_cpython_on_hard_strings():
    from navhealth.flightlog._collect import Collector
    from navhealth.flightlog._csv import _fast, parse_csv

    texts = _hard_decimals(np.random.default_rng(11), 4000)
    data = ("t\n" + "\n".join(texts) + "\n").encode("ascii")
    assert _fast(data, len(data), 1) is not None  # the fast path took every string
    out = Collector(10)
    table = parse_csv("imu.csv", data, ("t",), (), out)
    ref = np.array([float(s) for s in texts])  # CPython's correctly rounded strtod
    assert table is not None
    got = table.columns["t"]
    finite = np.isfinite(ref)
    assert got[finite].tobytes() == ref[finite].tobytes()
