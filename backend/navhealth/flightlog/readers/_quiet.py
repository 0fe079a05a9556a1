"""Third-party parsers' prints (pymavlink, pyulog) sent to the log at debug level (private).

pymavlink prints a line per damaged message (57 000 lines for one damaged log): nothing may
reach the service's stdout, and memory must not grow with the damage, so the first
``MAX_LINES`` lines go to the debug log and the rest are only counted.
"""

from __future__ import annotations

import contextlib
import io
import logging
from collections.abc import Iterator

#: lines logged one by one per parse; the rest are counted in one summary line
MAX_LINES = 100


class _LogWriter(io.TextIOBase):
    def __init__(self, logger: logging.Logger, prefix: str) -> None:
        self.logger, self.prefix = logger, prefix
        self.lines = 0
        self._partial = ""

    def writable(self) -> bool:
        return True

    def write(self, s: str) -> int:
        text = self._partial + s
        *done, self._partial = text.split("\n")
        self._partial = self._partial[-4096:]  # a line without an end stays bounded
        for line in done:
            self._emit(line)
        return len(s)

    def _emit(self, line: str) -> None:
        if not line.strip():
            return
        self.lines += 1
        if self.lines <= MAX_LINES:
            self.logger.debug("%s: %s", self.prefix, line[:500])

    def finish(self) -> None:
        if self._partial:
            self._emit(self._partial)
            self._partial = ""
        if self.lines > MAX_LINES:
            self.logger.debug(
                "%s: %d more output lines not logged", self.prefix, self.lines - MAX_LINES
            )


@contextlib.contextmanager
def output_to_debug_log(logger: logging.Logger, prefix: str) -> Iterator[_LogWriter]:
    """Redirect stdout and stderr into ``logger.debug`` (bounded) for the block."""
    w = _LogWriter(logger, prefix)
    try:
        with contextlib.redirect_stdout(w), contextlib.redirect_stderr(w):
            yield w
    finally:
        w.finish()
