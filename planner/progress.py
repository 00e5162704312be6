"""A progress bar for long runs, on a stream (stderr), with no dependency.

On a terminal it redraws one line in place (at most five times a second); on
a file or pipe it writes a plain line at every tenth of the work, so logs
stay short.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class ProgressBar:
    """Counts finished items out of ``total``.

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> bar = ProgressBar(4, label="plans", stream=out)
    >>> bar.update(4)
    >>> bar.close()
    >>> "4/4 plans" in out.getvalue()
    True
    """

    def __init__(self, total: int, *, label: str = "items", stream: TextIO | None = None, done: int = 0,
                 width: int = 30):
        self.total = max(0, int(total))
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.done = done
        self.errors = 0
        self.width = width
        self._start = time.monotonic()
        self._start_done = done
        self._last_draw = 0.0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._next_tenth = (10 * done // self.total + 1) if self.total else 11

    def update(self, n: int = 1, errors: int = 0) -> None:
        self.done += n
        self.errors += errors
        now = time.monotonic()
        if self._tty:
            if now - self._last_draw >= 0.2 or self.done >= self.total:
                self._draw(now, end="\r")
        elif self.total and 10 * self.done // self.total >= self._next_tenth:
            self._next_tenth = 10 * self.done // self.total + 1
            self._draw(now, end="\n")

    def _draw(self, now: float, end: str) -> None:
        self._last_draw = now
        frac = self.done / self.total if self.total else 1.0
        filled = int(round(self.width * frac))
        elapsed = now - self._start
        rate_done = self.done - self._start_done
        left = "?" if rate_done <= 0 else _clock(elapsed / rate_done * (self.total - self.done))
        errors = f", {self.errors} error(s)" if self.errors else ""
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"[{bar}] {self.done}/{self.total} {self.label}{errors}, {_clock(elapsed)} elapsed, "
                          f"{left} left{end}")
        self.stream.flush()

    def close(self) -> None:
        if self._tty:
            self._draw(time.monotonic(), end="\n")
