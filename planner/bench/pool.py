"""Worker processes for benchmark tasks, and a progress bar: no result is lost when a worker fails."""

from __future__ import annotations

import multiprocessing
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from planner.errors import ConfigError

from .tasks import error_text, failure_record

__all__ = ["Progress", "run_tasks"]


class Progress:
    """A plain-text progress bar on a stream (redrawn in place on a terminal, a few lines otherwise)."""

    def __init__(self, total: int, label: str = "", stream=None, width: int = 30):
        self.total, self.label, self.width = total, label, width
        self.stream = stream if stream is not None else sys.stderr
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_tenth = -1

    def update(self, failed: bool = False) -> None:
        self.done += 1
        self.failed += bool(failed)
        tenth = int(10 * self.done / max(self.total, 1))
        if self.tty or tenth != self._last_tenth or self.done == self.total:
            self._last_tenth = tenth
            self._draw()

    def _draw(self) -> None:
        frac = self.done / max(self.total, 1)
        filled = int(round(self.width * frac))
        elapsed = time.perf_counter() - self.t0
        left = elapsed / frac - elapsed if frac > 0 else float("nan")
        text = (f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total}"
                f" {elapsed:5.0f} s" + (f", ~{left:.0f} s left" if self.done < self.total else "")
                + (f", {self.failed} failed" if self.failed else ""))
        end = "\n" if (not self.tty or self.done == self.total) else ""
        self.stream.write(("\r" if self.tty else "") + text + end)
        self.stream.flush()


def _context():
    # spawn: workers start clean, not as copies of a parent that has OMPL and
    # fcl loaded, and each worker's peak memory is its own
    return multiprocessing.get_context("spawn")


def _run_isolated(worker: Callable[[dict], dict], task: dict) -> dict:
    with ProcessPoolExecutor(max_workers=1, mp_context=_context()) as pool:
        try:
            return pool.submit(worker, task).result()
        except BrokenProcessPool:
            return failure_record(task, "worker process died (crash, os._exit or out of memory)")
        except Exception as exc:
            return failure_record(task, error_text(exc))


def run_tasks(tasks: Sequence[dict], worker: Callable[[dict], dict], jobs: int = 2,
              fresh_process: bool = False, progress: Progress | None = None) -> list[dict]:
    """Run independent tasks in worker processes and keep every result.

    Parameters
    ----------
    tasks : sequence of dict
    worker : callable
        A module-level function (it is pickled by name) taking a task and
        returning its record.
    jobs : int
        Worker processes.
    fresh_process : bool
        A new process for every task (for per-task peak memory).
    progress : Progress, optional

    Returns
    -------
    list of dict
        One record per task, in the order of ``tasks``. A task whose worker
        raised, or whose process died, gets a record with ``error`` set
        instead of being lost.

    Notes
    -----
    One dead process breaks a whole ``ProcessPoolExecutor``, taking the other
    running tasks with it. The tasks left unfinished then run again, each in
    a process of its own, so that only the task that kills its process is
    recorded as failed.
    """
    if jobs < 1:
        raise ConfigError("jobs", jobs, "must be an integer >= 1")
    results: list[dict | None] = [None] * len(tasks)

    def done(i: int, record: dict) -> None:
        results[i] = record
        if progress is not None:
            progress.update(failed=record.get("error") is not None)

    pending = list(range(len(tasks)))
    if pending:
        with ProcessPoolExecutor(max_workers=min(jobs, len(pending)), mp_context=_context(),
                                 max_tasks_per_child=1 if fresh_process else None) as pool:
            futures = {pool.submit(worker, tasks[i]): i for i in pending}
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    done(i, fut.result())
                except BrokenProcessPool:
                    pass  # run again below, in a process of its own
                except Exception as exc:  # e.g. a record that cannot be pickled back
                    done(i, failure_record(tasks[i], error_text(exc)))
        pending = [i for i in pending if results[i] is None]
    if pending:
        with ThreadPoolExecutor(max_workers=jobs) as threads:
            futures = {threads.submit(_run_isolated, worker, tasks[i]): i for i in pending}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
    return results  # type: ignore[return-value]

