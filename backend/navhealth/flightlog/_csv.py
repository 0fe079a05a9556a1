"""CSV members of format v1: a fast vectorised parser with a precise slow fallback (private).

The fast path hands the whole member to Arrow's C++ CSV reader (``pyarrow.csv``), whose float
parser (fast_float) is correctly rounded, which checks that every row has the header's number
of fields and takes about 0.05 us per value (numpy's ``loadtxt``, used before, took 0.2 us: a
1 h log spent 1.1 s in it). Only when it refuses the member does the slow path walk the lines
in Python to name every bad line and cell (capped per check).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from pyarrow import ArrowException, float64, py_buffer
from pyarrow import csv as pa_csv

from ._collect import Collector
from ._kernels import MAX_CHARS, format_rows

FloatArray = NDArray[np.float64]
_BOM = b"\xef\xbb\xbf"


class Table(NamedTuple):
    """Parsed CSV member: columns by name, the file line of each row, cells already reported."""

    columns: dict[str, FloatArray]
    lines: NDArray[np.int64]
    reported: dict[str, NDArray[np.bool_]]

    @property
    def nrows(self) -> int:
        return int(self.lines.size)


def _cell_text(cell: bytes) -> str:
    text = cell.decode("utf-8", errors="replace").strip()
    return text if len(text) <= 40 else text[:37] + "..."


def _check_header(
    member: str,
    names: list[str],
    required: Sequence[str],
    groups: Sequence[Sequence[str]],
    out: Collector,
) -> set[str]:
    """Header problems; returns the names usable as columns (known and unique)."""
    known = list(required) + [c for g in groups for c in g]
    seen: dict[str, int] = {}
    for name in names:
        seen[name] = seen.get(name, 0) + 1
    usable = set()
    for name, count in seen.items():
        if name == "":
            out.add(member, "empty column name in the header", line=1)
        elif count > 1:
            out.add(member, f"duplicate column (appears {count} times)", line=1, column=name)
        elif name not in known:
            out.add(
                member,
                f"unexpected column (allowed: {','.join(known)})",
                line=1,
                column=name,
            )
        else:
            usable.add(name)
    for name in required:
        if name not in seen:
            out.add(member, "missing column", line=1, column=name)
    for group in groups:
        present = [c for c in group if c in seen]
        if present and len(present) != len(group):
            missing = [c for c in group if c not in seen]
            out.add(
                member,
                f"optional columns {','.join(group)} come all together or not at all; "
                f"missing {','.join(missing)}",
                line=1,
                column=missing[0],
            )
    return usable


def _fast(data: bytes, end: int, ncols: int) -> FloatArray | None:
    """Parse the rows ``data[start:end]`` (whole lines, no copy) or ``None`` to ask for the slow
    path (any row Arrow refuses: a blank line, a wrong field count, a cell that is no number)."""
    names = [f"c{j}" for j in range(ncols)]
    try:
        table = pa_csv.read_csv(
            py_buffer(data).slice(0, end),  # trailing line ends cut: they are allowed
            read_options=pa_csv.ReadOptions(
                skip_rows=1, column_names=names, use_threads=False, block_size=1 << 24
            ),
            # a blank line is a one-field row, refused, so that the slow path names it
            parse_options=pa_csv.ParseOptions(
                delimiter=",", quote_char=False, ignore_empty_lines=False
            ),
            # no null spellings: an empty cell is an error, named by the slow path
            convert_options=pa_csv.ConvertOptions(
                column_types=dict.fromkeys(names, float64()),
                null_values=[],
                strings_can_be_null=False,
            ),
        )
    except (ArrowException, ValueError):
        return None
    if table.num_columns != ncols or table.num_rows == 0:
        return None
    arr = np.empty((table.num_rows, ncols), dtype=np.float64)
    for j in range(ncols):
        arr[:, j] = table.column(j).to_numpy()
    return arr


def _slow(
    member: str, body: bytes, ncols: int, out: Collector, names: list[str]
) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.bool_]]:
    """Line-by-line parse naming every bad line and cell; bad cells become NaN."""
    raw = body.split(b"\n")
    vals = np.full((len(raw), ncols), np.nan)
    bad = np.zeros((len(raw), ncols), dtype=bool)
    keep = np.ones(len(raw), dtype=bool)
    wrong: list[tuple[int, int]] = []  # (row, fields found)
    cells_bad: list[list[tuple[int, str]]] = [[] for _ in range(ncols)]
    for i, line in enumerate(raw):
        cells = line.split(b",")
        if len(cells) != ncols:
            keep[i] = False
            wrong.append((i, 0 if not line.strip() else len(cells)))
            continue
        try:
            if b"_" in line:
                raise ValueError
            vals[i] = [float(c) for c in cells]
        except ValueError:
            for j, c in enumerate(cells):
                try:
                    if b"_" in c:
                        raise ValueError
                    vals[i, j] = float(c)
                except ValueError:
                    bad[i, j] = True
                    cells_bad[j].append((i, _cell_text(c)))
    all_lines = np.arange(2, len(raw) + 2, dtype=np.int64)
    if wrong:
        rows = np.array([w[0] for w in wrong])
        found = {w[0]: w[1] for w in wrong}

        def msg(i: int) -> str:
            n = found[i]
            if n == 0:
                return "empty line"
            return f"expected {ncols} values (as in the header), found {n}"

        out.add_rows(member, None, rows, all_lines, msg, "the wrong number of values")
    for j, items in enumerate(cells_bad):
        if not items:
            continue
        rows = np.array([it[0] for it in items])
        text = dict(items)

        def msg_cell(i: int, text: dict[int, str] = text) -> str:
            return f"not a number ({text[i]!r})" if text[i] else "empty value"

        out.add_rows(member, names[j], rows, all_lines, msg_cell, "values that are not numbers")
    return vals[keep], all_lines[keep], bad[keep]


def parse_csv(
    member: str,
    data: bytes,
    required: Sequence[str],
    groups: Sequence[Sequence[str]],
    out: Collector,
) -> Table | None:
    """Parse one CSV member; problems go to ``out``; ``None`` when nothing could be read.

    Non-finite values are reported here too (every column, every cell, capped).
    """
    if data.startswith(_BOM):
        data = data[len(_BOM) :]
    nl = data.find(b"\n")
    header_b = data if nl < 0 else data[:nl]
    try:
        header = header_b.decode("ascii").strip("\r")
    except UnicodeDecodeError:
        out.add(member, "header is not ASCII text", line=1)
        return None
    if not header.strip():
        out.add(member, "empty member: no header line", line=1)
        return None
    names = [h.strip() for h in header.split(",")]
    usable = _check_header(member, names, required, groups, out)
    start, end = nl + 1, len(data)
    while end > start and data[end - 1] in b"\r\n":  # trailing line ends are allowed
        end -= 1
    if nl < 0 or end <= start:
        out.add(member, "no data rows", line=2)
        return None
    ncols = len(names)
    arr = _fast(data, end, ncols)
    if arr is not None:
        lines = np.arange(2, arr.shape[0] + 2, dtype=np.int64)
        bad = np.zeros(arr.shape, dtype=bool)
    else:
        body = data[start:end]
        if b"\r" in body:
            body = body.replace(b"\r\n", b"\n")
        arr, lines, bad = _slow(member, body, ncols, out, names)
    columns: dict[str, FloatArray] = {}
    reported: dict[str, NDArray[np.bool_]] = {}
    for j, name in enumerate(names):
        if name not in usable:
            continue
        col = arr[:, j]
        nonfinite = ~np.isfinite(col) & ~bad[:, j]
        if nonfinite.any():
            idx = np.flatnonzero(nonfinite)

            def msg(i: int, col: FloatArray = col) -> str:
                v = float(col[i])
                return f"not finite ({v!r})"

            out.add_rows(member, name, idx, lines, msg, "non-finite values")
        columns[name] = col
        reported[name] = bad[:, j] | nonfinite
    return Table(columns, lines, reported)


def format_rows_bytes(matrix: FloatArray) -> bytes:
    """CSV rows (LF line ends, no header) of a finite float64 matrix, each value exact.

    Every value is written with Grisu2 digits (:mod:`._kernels`): a decimal string that a
    correctly rounded parser reads back to the same float64, as short as CPython ``repr``
    for all but about 0.1 % of values (then up to 17 digits), laid out like ``repr``.
    """
    m = np.ascontiguousarray(matrix, dtype=np.float64)
    if not np.isfinite(m).all():
        raise ValueError("cannot format non-finite values (format v1 forbids NaN and inf)")
    out = np.empty(m.size * MAX_CHARS, dtype=np.uint8)
    used = format_rows(m, m.view(np.uint64), out)
    return out[:used].tobytes()


def format_csv(names: Sequence[str], matrix: FloatArray) -> bytes:
    """CSV bytes (header line, LF line ends) with exact round-trip float formatting.

    Parameters
    ----------
    names : sequence of str
        Column names (the header).
    matrix : (n, len(names)) array of float64
        Finite values; the caller checks finiteness (the writer refuses NaN and inf).

    Returns
    -------
    bytes
        ASCII text; :func:`parse_csv` reads every value back bit for bit (see
        :func:`format_rows_bytes`).
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.ndim != 2 or matrix.shape[1] != len(names):
        raise ValueError(f"need a ({len(names)},)-column matrix, got shape {matrix.shape}")
    head = (",".join(names) + "\n").encode("ascii")
    if matrix.shape[0] == 0:
        return head
    return head + format_rows_bytes(matrix)
