"""One wall-clock budget that every stage of :func:`planner.pipeline.plan` draws from.

Every stage (the steering analysis, the pre-checks, each OMPL solve and its
simplifier, the chain search's batches) asks one :class:`Budget` how much is
left, and the policy of how they share it lives here with it, so that the
time limit has one name and no stage carries a time literal of its own.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar

from planner.errors import BudgetSpent, ConfigError

__all__ = ["Budget", "PlanCancelled", "checkpoint"]


class PlanCancelled(Exception):
    """Raised by :func:`checkpoint` once the running plan's cancel checker has said true.

    Control flow, not an error a caller sees: :func:`planner.pipeline.plan`
    catches it and answers ``cancelled``. It lets a cancel stop work that
    holds no budget of its own (a whole-chain verification, the
    continuous-curvature fit) without a ``stop`` argument in every signature.
    """


# The budget of the plan running in this context (thread, task), watched by checkpoint(); None outside plan().
_WATCHED: ContextVar[Budget | None] = ContextVar("trailer_planner_watched_budget", default=None)


def checkpoint() -> None:
    """Raise :class:`PlanCancelled` if the plan running in this context has been cancelled; else nothing.

    Cheap (a context-variable read; the cancel checker is asked only within
    a plan that has one), so it may sit between any two units of work of
    tens of milliseconds. Outside :func:`planner.pipeline.plan` it does
    nothing. The time limit never raises here: the stages end on it
    themselves, with what they have.

    Examples
    --------
    >>> checkpoint()  # no plan is running: nothing happens
    >>> b = Budget(1.0, cancel=lambda: True)
    >>> with b.watched():
    ...     try:
    ...         checkpoint()
    ...     except PlanCancelled:
    ...         print("cancelled")
    cancelled
    """
    budget = _WATCHED.get()
    if budget is not None and budget.cancelled():
        raise PlanCancelled


class Budget:
    """Seconds of wall time shared by the steering limit, stage 1 (OMPL + repairs) and stage 2 (chain search).

    The clock starts when the budget is made. Stages check :meth:`remaining`
    between units of work and start none once it is spent; a unit of work
    that has started runs to its end. So :func:`planner.pipeline.plan`
    returns at most this much after ``time_limit``:

    * the steering limit (computed first, cached per vehicle), which polls
      the budget between its step responses (:meth:`check`): one step
      response at most;
    * the pre-checks of a plan (the chain standing at its start, the goal
      unit's body at the goal, the goal's reachability), each polled when it
      ends: the first one (the map's distance field, built once per grid) at
      most; a spent budget stops the plan there and its reason names the step;
    * stage 1: each OMPL solve is handed at most what is left, then pays its
      set-up, its simplification (at most :meth:`simplify_allowance`;
      unbounded but deterministic with ``max_iterations``), segment recovery
      and one whole-chain verification;
    * stage 2: one batch of expansions (``SearchOptions.batch`` nodes, their
      primitives rolled out together, plus at most two analytic shots);
    * the final verification of the path and its speed profile.

    The overrun a plan had is in its statistics (``budget_overrun``); the
    benchmark's ``budget`` section measures it over many limits.

    The share policy (how the stages divide the budget) is the class's
    constants, each with its reason: :attr:`MIN_ATTEMPT`,
    :attr:`ATTEMPT_FRACTION`, :attr:`ATTEMPT_FLOOR`, :attr:`IMPROVE_ROOM`,
    :attr:`PROBE_ROOM`, :attr:`SIMPLIFY_FRACTION`, :attr:`SIMPLIFY_EXTRA`,
    :attr:`SIGNIFICANT_PRECHECKS`; the request's ``stage1_share`` is the one
    share a caller sets. No stage keeps a clock of its own beside it.

    A ``cancel`` callable (a planner server's cancel checker) is polled with
    the clock: once it returns true the budget counts as spent for good
    (:meth:`cancelled`), so every stage stops at its next poll as it would at
    the time limit, and :func:`planner.pipeline.plan` answers ``cancelled``.
    Work that holds no budget (a whole-chain verification, the
    continuous-curvature fit, a stage-2 batch's steps) polls it through
    :func:`checkpoint` while :meth:`watched`, so a cancel does not wait for
    such a unit of work to end.

    Parameters
    ----------
    time_limit : float
        Seconds, > 0.
    clock : callable, optional
        Monotonic clock in seconds; default :func:`time.perf_counter`.
    cancel : callable, optional
        ``cancel() -> bool``, cheap and not raising; true stops the plan.

    Examples
    --------
    >>> b = Budget(2.0)
    >>> 0.0 < b.remaining() <= 2.0, b.expired()
    (True, False)
    >>> b.share(0.25) <= 0.5
    True
    """

    __slots__ = ("_cancel", "_cancelled", "clock", "started", "time_limit")

    # The share policy: how the stages of a plan divide the one budget. Named here so that no stage
    # carries a time literal of its own; each says why it has the value it has.

    #: Stage 1 starts no attempt with this little (s) left of its share: OMPL's set-up alone costs more.
    MIN_ATTEMPT = 0.01
    #: An attempt that finds a path stops soon after (``improve_time``); one that cannot burns all it is
    #: given, so no attempt but the last takes more than this fraction of stage 1's share ...
    ATTEMPT_FRACTION = 0.25
    #: ... nor less than this (s), so that a short budget still gives OMPL a real try.
    ATTEMPT_FLOOR = 0.5
    #: The first attempt's improvement window is worth its cost only while more than this many such
    #: windows are left of stage 1's share; repairs stop at their first solution.
    IMPROVE_ROOM = 4.0
    #: The stage-2 probe runs only while stage 1's share has room for it and a repair after it: this
    #: fraction of the whole budget; with less, stage 1 hands over at once.
    PROBE_ROOM = 0.25
    #: OMPL's simplifier may take this fraction of what its solve was handed, plus :attr:`SIMPLIFY_EXTRA` s.
    SIMPLIFY_FRACTION = 0.25
    SIMPLIFY_EXTRA = 0.02
    #: A reason names what the pre-checks used of the budget once that is at least this fraction of it.
    SIGNIFICANT_PRECHECKS = 0.1

    def __init__(self, time_limit: float, clock: Callable[[], float] | None = None,
                 cancel: Callable[[], bool] | None = None):
        if cancel is not None and not callable(cancel):
            raise ConfigError("cancel", type(cancel).__name__, "must be a function of no arguments returning a bool")
        self._cancel = cancel
        self._cancelled = False
        if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float)) or not (
                math.isfinite(time_limit) and time_limit > 0):
            raise ConfigError("time_limit", time_limit, "must be a positive number of seconds")
        self.time_limit = float(time_limit)
        self.clock = clock or time.perf_counter
        self.started = self.clock()

    @contextmanager
    def watched(self) -> Iterator[Budget]:
        """Within the block, :func:`checkpoint` raises :class:`PlanCancelled` once this budget is cancelled."""
        token = _WATCHED.set(self)
        try:
            yield self
        finally:
            _WATCHED.reset(token)

    def elapsed(self) -> float:
        """Seconds since the budget was made."""
        return self.clock() - self.started

    def cancelled(self) -> bool:
        """Whether ``cancel`` has returned true (asked now, remembered once true)."""
        if not self._cancelled and self._cancel is not None and self._cancel():
            self._cancelled = True
        return self._cancelled

    def remaining(self) -> float:
        """Seconds left (negative once overrun; 0 once cancelled)."""
        left = self.time_limit - self.elapsed()
        return min(left, 0.0) if self.cancelled() else left

    def expired(self) -> bool:
        return self.remaining() <= 0.0

    def share(self, fraction: float, *, minimum: float = 0.0) -> float:
        """At most ``fraction`` of the whole budget (but ``minimum``), and never more than is left."""
        return max(0.0, min(self.remaining(), max(minimum, fraction * self.time_limit)))

    def check(self, step: str) -> None:
        """Raise :class:`~planner.errors.BudgetSpent` naming ``step`` once the budget is spent.

        The poll of a step made of several units of work (the steering
        analysis' step responses, the pre-checks of a plan): it stops between
        them, and the message says which step used the time.

        Examples
        --------
        >>> ticks = iter([0.0, 0.5, 2.5])
        >>> b = Budget(1.0, clock=lambda: next(ticks))
        >>> b.check("step one")
        >>> b.check("step two")
        Traceback (most recent call last):
        ...
        planner.errors.BudgetSpent: the 1 s time budget ran out during step two (2.50 s)
        """
        elapsed = self.elapsed()
        if elapsed >= self.time_limit or self.cancelled():
            raise BudgetSpent(step, elapsed, self.time_limit)

    def poll(self, step: str) -> Callable[[], None]:
        """:meth:`check` for ``step`` as a function of no arguments, for a step that takes a poll."""
        return lambda: self.check(step)

    def stage_share(self, fraction: float | None) -> float:
        """The elapsed time (s) by which a stage must end: ``fraction`` of the budget (``None``: all of it).

        Stage 1 takes ``stage1_share`` of the budget when stage 2 can follow,
        the whole budget otherwise.
        """
        return self.remaining() if fraction is None else self.share(fraction)

    def attempt_times(self, stage_end: float, *, first: bool, last: bool,
                      improve_time: float | None) -> tuple[float, float] | None:
        """``(share, improve)`` (s) for the next stage-1 attempt, or ``None`` when it has no room.

        ``stage_end`` is the elapsed time by which the stage ends (from
        :meth:`stage_share`). No attempt starts with :attr:`MIN_ATTEMPT` s or
        less left, nor once cancelled. The last attempt is handed all that is
        left; the others at most :attr:`ATTEMPT_FRACTION` of the stage's share
        but at least :attr:`ATTEMPT_FLOOR` s (never more than is left). The
        improvement window is ``improve_time`` on the first attempt while more
        than :attr:`IMPROVE_ROOM` windows are left, 0 otherwise.
        """
        left = stage_end - self.elapsed()
        if left <= self.MIN_ATTEMPT or self.cancelled():
            return None
        share = left if last else min(left, max(self.ATTEMPT_FLOOR, stage_end * self.ATTEMPT_FRACTION))
        improve = improve_time if (first and improve_time is not None
                                   and left > self.IMPROVE_ROOM * improve_time) else 0.0
        return share, improve

    def improve_window(self, stage_end: float, improve: float) -> float | None:
        """Seconds to improve a verified first solution (``improve`` from :meth:`attempt_times`), or None.

        Only with time to spare: while more than :attr:`IMPROVE_ROOM` such
        windows are still left of stage 1's share (ending at ``stage_end``)
        now that the first path has been verified; otherwise the verified
        path is the answer as it is.
        """
        if improve <= 0 or stage_end - self.elapsed() <= self.IMPROVE_ROOM * improve or self.cancelled():
            return None
        return improve

    def probe_room(self, stage_end: float) -> bool:
        """Whether stage 1's share (ending at ``stage_end``) leaves room for the probe and a repair."""
        return not (stage_end - self.elapsed() < self.PROBE_ROOM * self.time_limit)

    @classmethod
    def simplify_allowance(cls, solve_time: float) -> float:
        """Seconds OMPL's simplifier may take after a solve handed ``solve_time`` s."""
        return cls.SIMPLIFY_FRACTION * float(solve_time) + cls.SIMPLIFY_EXTRA

    def ran_out(self) -> bool:
        """Whether the clock (not a cancel) has spent the budget; asks no cancel checker."""
        return self.elapsed() >= self.time_limit

    def overrun(self) -> float:
        """Seconds past the limit so far (0 while within it); a bookkeeping figure, so it does not poll ``cancel``."""
        return max(0.0, self.elapsed() - self.time_limit)
