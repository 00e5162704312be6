"""Progress of a long :func:`planner.pipeline.plan`, for whoever wants to show it.

:func:`~planner.pipeline.plan` takes an optional ``progress`` callable and
calls it with a :class:`Progress` at each stage of each attempt; the library
itself never prints. :class:`TerminalProgress` is such a callable that
rewrites one status line on a terminal (the CLI uses it on stderr when stderr
is a TTY).

Examples
--------
>>> seen = []
>>> seen.append(Progress("plan tractor", 1, 16, 0.0, 5.0))
>>> seen[0].line()
'attempt 1/16: plan tractor, 5.0 s left'
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TextIO

__all__ = ["Progress", "ProgressCallback", "TerminalProgress"]


@dataclass(frozen=True)
class Progress:
    """Where a plan stands (times in s).

    Attributes
    ----------
    stage : str
        ``"check start"``, ``"plan tractor"``, ``"verify chain"``, ``"repair"`` (stage 1, per
        attempt) or ``"chain search"`` (stage 2).
    attempt : int
        1-based attempt number of stage 1 (0 outside its attempts).
    max_attempts : int
    elapsed, time_left : float
        Since :func:`plan` began, and what remains of the budget.
    note : str
        What the stage found or changed (e.g. the repair made).
    """

    stage: str
    attempt: int
    max_attempts: int
    elapsed: float
    time_left: float
    note: str = ""

    def line(self) -> str:
        head = f"attempt {self.attempt}/{self.max_attempts}: " if self.attempt else ""
        tail = f" ({self.note})" if self.note else ""
        return f"{head}{self.stage}, {max(0.0, self.time_left):.1f} s left{tail}"


ProgressCallback = Callable[[Progress], None]


class TerminalProgress:
    """Rewrite one status line on ``stream`` per :class:`Progress`; :meth:`close` clears it.

    Meant for an interactive terminal: callers check ``stream.isatty()`` first,
    so logs and pipes never receive carriage returns.
    """

    def __init__(self, stream: TextIO, prefix: str = "plan"):
        self.stream = stream
        self.prefix = prefix
        self._width = 0

    def __call__(self, progress: Progress) -> None:
        text = f"{self.prefix}: {progress.line()}"
        pad = max(0, self._width - len(text))
        self.stream.write("\r" + text + " " * pad)
        self.stream.flush()
        self._width = len(text)

    def close(self) -> None:
        if self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self.stream.flush()
            self._width = 0
