"""Validation problems and the one error the flight-log reader raises."""

from __future__ import annotations

from typing import Any, NamedTuple

#: How many problems ``str(FlightLogError)`` lists before "... and N more".
MAX_LISTED = 200


class Problem(NamedTuple):
    """One thing wrong with a flight log, and where it is.

    ``member`` is the ZIP member (``imu.csv``; ``None`` for the archive itself), ``line`` the
    1-based line in that member (the CSV header is line 1), ``column`` the CSV column name or,
    in ``manifest.json``, the dotted key (``imu.rate_hz``).
    """

    member: str | None
    line: int | None
    column: str | None
    message: str

    def __str__(self) -> str:
        where = []
        if self.member is not None:
            where.append(self.member)
        if self.line is not None:
            where.append(f"line {self.line}")
        place = " ".join(where)
        if self.column is not None:
            word = "key" if (self.member or "").endswith(".json") else "column"
            place = f"{place}, {word} {self.column}" if place else f"{word} {self.column}"
        return f"{place}: {self.message}" if place else self.message

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict ``{"member", "line", "column", "message"}``."""
        return self._asdict()


class FlightLogError(ValueError):
    """A flight log is invalid; ``problems`` lists everything found, each with its place."""

    def __init__(self, problems: list[Problem], source: str | None = None) -> None:
        if not problems:
            raise ValueError("FlightLogError needs at least one problem")
        self.problems: list[Problem] = list(problems)
        self.source = source
        super().__init__(self._render())

    def _render(self) -> str:
        n = len(self.problems)
        head = f"invalid flight log{f' {self.source}' if self.source else ''}: "
        head += f"{n} problem{'s' if n != 1 else ''}"
        lines = [head] + [f"  - {p}" for p in self.problems[:MAX_LISTED]]
        if n > MAX_LISTED:
            lines.append(f"  … and {n - MAX_LISTED} more")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self._render()

    def to_json(self) -> list[dict[str, Any]]:
        """Every problem as ``{"member", "line", "column", "message"}`` (the API's 422 body)."""
        return [p.to_dict() for p in self.problems]
