"""Problem collector shared by the reader's stages (private)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .errors import Problem


class Collector:
    """Accumulates problems; per-check row reports are capped at ``max_rows``."""

    def __init__(self, max_rows: int) -> None:
        self.problems: list[Problem] = []
        self.max_rows = max_rows

    def __bool__(self) -> bool:
        return bool(self.problems)

    def __len__(self) -> int:
        return len(self.problems)

    def add(
        self,
        member: str | None,
        message: str,
        *,
        line: int | None = None,
        column: str | None = None,
    ) -> None:
        self.problems.append(Problem(member, line, column, message))

    def add_rows(
        self,
        member: str,
        column: str | None,
        idx: NDArray[np.intp],
        lines: NDArray[np.int64],
        message: Callable[[int], str],
        what: str,
    ) -> None:
        """Report rows ``idx`` (indices into ``lines``), at most ``max_rows`` one by one.

        ``message(i)`` renders row ``i``'s problem; ``what`` names it in the summary line
        ("… and 12 more lines with <what>").
        """
        idx = np.asarray(idx)
        for i in idx[: self.max_rows].tolist():
            self.add(member, message(i), line=int(lines[i]), column=column)
        rest = idx.size - self.max_rows
        if rest > 0:
            last = int(lines[idx[-1]])
            self.add(
                member,
                f"… and {rest} more line{'s' if rest != 1 else ''} with {what} (last: line {last})",
                column=column,
            )
