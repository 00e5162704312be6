"""Feasibility matrices: one plan per (vehicle, from station, to station), on worker processes or Dask.

:func:`matrix` answers "which vehicle can drive from which station to which,
how far, how long, with what clearance" by running :func:`planner.plan` for
every ordered pair of stations and every vehicle::

    import planner
    table = planner.matrix(planner.load_map("maps/warehouse.yaml"),
                           [planner.load_vehicle("tugger-train")],
                           planner.load_stations("site.stations.yaml"),
                           request={"time_limit": 5.0, "seed": 0})
    table.to_csv(); table.row("tugger-train", "bay", "dock-1").travel_time

Execution
---------
* ``client``: a ``dask.distributed.Client`` (an existing cluster); otherwise
  ``backend="auto"`` starts a local Dask cluster of ``workers`` single-thread
  processes when ``dask[distributed]`` is installed (the ``cluster`` extra),
  else a pool of ``workers`` local processes (``concurrent.futures``);
  ``backend="inline"`` plans in this process.
* The map, vehicles, stations and request template reach each worker once: a
  Dask worker plugin (registered with the scheduler, so a replacement worker
  gets it too) or the process pool's initializer, which reads them from a
  file (see :func:`planner.matrices.tasks.install_from_file`). A task carries
  only the job's token and its (vehicle, from, to, seed) tuples.
* Tasks are grouped into chunks, large first and shrinking towards the end
  (guided scheduling), so per-task overhead is paid rarely while the last
  chunks still balance the workers.
* A worker that dies takes its chunk with it: Dask runs it again elsewhere (up
  to the scheduler's ``allowed-failures``); a chunk that still kills its
  workers is split and each pair run alone, so only the pair that kills a
  worker becomes an error row. The process pool is rebuilt likewise; a pool
  whose workers all die before any has started is no chunk's fault, and
  after three such pools in a row the run stops with a ClusterError.
* Worker processes ignore the terminal's Ctrl-C; a stop (Ctrl-C, SIGTERM)
  cancels what runs, kills the pool's workers rather than waiting for their
  plans, and closes the journal before the cluster.
* Rows are appended to a journal (JSON lines, fsynced, locked while a run
  holds it) as chunks complete; ``resume=True`` reads it back and plans only
  what is missing. Rows with status ``error`` (a task failed) are planned
  again on resume; a record that is not one of this matrix's rows is damage
  (a ConfigError naming the line).

Determinism
-----------
Each pair's seed is derived from (base seed, vehicle, from, to), never from
the order in which workers pick tasks, and every plan stands alone (OMPL is
re-seeded per run, see :mod:`planner.sampling.tractor`). With ``max_iterations`` set
(and a ``time_limit`` that is only a safety cap) the matrix is identical
whatever the number of workers or the backend; time-limited plans vary with
load, as single plans do.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import itertools
import json
import math
import os
import time
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

from planner.core.progress import ProgressBar
from planner.errors import ClusterError, ConfigError, InputError, OptionalDependencyError
from planner.io.pathio import path_from_dict, path_to_dict
from planner.model.goalunit import goal_unit_index
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose
from planner.model.vehicle import Vehicle, load_vehicle, vehicle_to_dict
from planner.pipeline import FLAT_FIELDS, PlanRequest

from .journal import Journal
from .stations import StationSet, check_inside, check_pair_count
from .tasks import ERROR, Context, error_row, held_interrupts, plan_one, run_chunk

__all__ = ["CLUSTER_HINT", "ERROR", "MatrixRow", "MatrixTable", "check_inputs", "chunk_sizes", "matrix", "pair_seed"]

CLUSTER_HINT = "pip install 'trailer-planner[cluster]' (dask[distributed])"
_CSV_COLUMNS = ("vehicle", "from", "to", "status", "reason", "length_m", "cusps", "travel_time_s",
                "min_clearance_m", "clearance_unit", "peak_joint_ratio", "stage", "seed", "attempts",
                "plan_time_s", "worker")


@dataclass(frozen=True)
class MatrixRow:
    """One (vehicle, from, to) plan of a matrix. Lengths in m, times in s.

    Attributes
    ----------
    vehicle, from_station, to_station : str
    status : str
        A :class:`planner.PlanStatus` value, or ``"error"`` when the task failed
        (``reason`` then holds the exception).
    reason : str
    seed : int
        The pair's seed (:func:`pair_seed`).
    length, cusps, travel_time : float, int, float or None
        Path length, changes of direction, duration of the speed profile (success only).
    min_clearance, clearance_unit : float, str or None
        Smallest obstacle clearance of any unit along the path, and which unit.
    peak_joint_ratio : float or None
        Largest ``|theta_i| / theta_i,limit`` along the path (< 1 means inside every limit).
    stage : str or None
        Which stage of the planner solved it (``tractor``/``chain``) when the planner says.
    attempts : int
    plan_time : float
        Wall time of the plan on its worker (not part of :meth:`outcome`).
    worker : str
        ``host:pid`` of the process that planned it (not part of :meth:`outcome`).
    path : TractorPath or None
        Only with ``keep_paths=True``.
    """

    vehicle: str
    from_station: str
    to_station: str
    status: str
    reason: str
    seed: int
    length: float | None = None
    cusps: int | None = None
    travel_time: float | None = None
    min_clearance: float | None = None
    clearance_unit: str | None = None
    peak_joint_ratio: float | None = None
    stage: str | None = None
    attempts: int = 0
    plan_time: float = 0.0
    worker: str = ""
    path: Any = field(default=None, repr=False, compare=False)

    @property
    def key(self) -> tuple[str, str, str]:
        return (self.vehicle, self.from_station, self.to_station)

    @property
    def ok(self) -> bool:
        return self.status == "success"

    def outcome(self) -> tuple:
        """Every field that the inputs and seed determine.

        Not the timing, the worker, the path object, nor ``reason``: the
        planner's reasons quote how long a stage took.
        """
        return tuple(getattr(self, f.name) for f in fields(self)
                     if f.name not in ("plan_time", "worker", "path", "reason"))

    def to_dict(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "path"}
        if self.path is not None:

            out["path"] = path_to_dict(self.path)
        return out

    @classmethod
    def from_dict(cls, data: Mapping) -> MatrixRow:
        values = {f.name: data.get(f.name, f.default) for f in fields(cls) if f.name != "path"}
        path = data.get("path")
        if path is not None:

            path = path_from_dict(path)
        return cls(**values, path=path)


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(round(value, 6)) if math.isfinite(value) else ""
    return str(value)


@dataclass(frozen=True)
class MatrixTable:
    """The rows of a matrix in a fixed order (vehicles, then pairs in the stations' order).

    ``planned`` rows were planned by this call, ``resumed`` read back from the
    journal; ``wall_time`` (s) covers this call's planning, ``workers`` and
    ``backend`` say how it ran.
    """

    rows: tuple[MatrixRow, ...]
    vehicles: tuple[str, ...]
    stations: StationSet
    request: dict
    planned: int = 0
    resumed: int = 0
    wall_time: float = 0.0
    workers: int = 1
    backend: str = "inline"
    chunks: int = 0

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    @property
    def errors(self) -> tuple[MatrixRow, ...]:
        return tuple(r for r in self.rows if r.status == ERROR)

    @property
    def complete(self) -> bool:
        """True when every row is a planning outcome (no task failed)."""
        return not self.errors

    def row(self, vehicle: str, from_station: str, to_station: str) -> MatrixRow:
        for r in self.rows:
            if r.key == (vehicle, from_station, to_station):
                return r
        raise KeyError((vehicle, from_station, to_station))

    def for_vehicle(self, vehicle: str) -> tuple[MatrixRow, ...]:
        return tuple(r for r in self.rows if r.vehicle == vehicle)

    def plan_time_sum(self) -> float:
        """Sum of the planned rows' own plan times (s): the work, without scheduling."""
        return float(sum(r.plan_time for r in self.rows))

    def to_csv(self) -> str:
        """Long form: one line per (vehicle, from, to); empty cells where a value does not apply."""
        buf = io.StringIO()
        import csv

        w = csv.writer(buf, lineterminator="\n")
        w.writerow(_CSV_COLUMNS)
        for r in self.rows:
            w.writerow([_csv_cell(v) for v in (
                r.vehicle, r.from_station, r.to_station, r.status, r.reason, r.length, r.cusps, r.travel_time,
                r.min_clearance, r.clearance_unit, r.peak_joint_ratio, r.stage, r.seed, r.attempts, r.plan_time,
                r.worker)])
        return buf.getvalue()

    def to_dict(self) -> dict:
        return {
            "vehicles": list(self.vehicles),
            "stations": self.stations.to_dict()["stations"],
            "request": self.request,
            "run": {"planned": self.planned, "resumed": self.resumed, "wall_time": self.wall_time,
                    "workers": self.workers, "backend": self.backend, "chunks": self.chunks,
                    "plan_time_sum": self.plan_time_sum()},
            "rows": [r.to_dict() for r in self.rows],
        }


_ROW_TEXT = ("vehicle", "from_station", "to_station", "status", "reason")
_ROW_OPTIONAL_TEXT = ("clearance_unit", "stage", "worker")
_ROW_NUMBERS = ("length", "travel_time", "min_clearance", "peak_joint_ratio", "plan_time")
_ROW_COUNTS = ("cusps", "attempts")


def _journal_row(record: dict, line: int, source: str, seeds: Mapping[tuple, int]) -> MatrixRow:
    """A journal record as a row, or a ConfigError naming the line when it is not one of this matrix's rows.

    The journal's fingerprint says it was written for these inputs; a record
    that does not read as a row of them (a field of the wrong type, a pair the
    matrix does not plan, another seed) is damage, refused in one line rather
    than resumed from.
    """
    from planner.pipeline import PlanStatus

    def damaged(what: str) -> ConfigError:
        return ConfigError("journal", source, f"line {line}: {what}: the journal is damaged (remove it to start over)")

    known = {f.name for f in fields(MatrixRow)}
    unknown = sorted(set(record) - known)
    if unknown:
        raise damaged(f"unknown field {unknown[0]!r}")
    for name in _ROW_TEXT:
        if not isinstance(record.get(name), str):
            raise damaged(f"{name} must be a string")
    for name in _ROW_OPTIONAL_TEXT:
        if not isinstance(record.get(name), (str, type(None))):
            raise damaged(f"{name} must be a string")
    for name in _ROW_NUMBERS:
        value = record.get(name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                  or not math.isfinite(value)):
            raise damaged(f"{name} must be a finite number")
    for name in _ROW_COUNTS:
        value = record.get(name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)):
            raise damaged(f"{name} must be an integer")
    if record["status"] not in {s.value for s in PlanStatus} | {ERROR}:
        raise damaged(f"unknown status {record['status']!r}")
    key = (record["vehicle"], record["from_station"], record["to_station"])
    if key not in seeds:
        raise damaged(f"{' -> '.join(key)} is not a row of this matrix")
    if record.get("seed") != seeds[key]:
        raise damaged(f"seed {record.get('seed')!r} is not this pair's seed")
    if record.get("path") is not None and not isinstance(record["path"], dict):
        raise damaged("path must be a path mapping")
    try:
        return MatrixRow.from_dict(record)
    except InputError as exc:  # a kept path that does not read back
        raise damaged(str(exc)) from None


def pair_seed(base_seed: int, vehicle: str, from_station: str, to_station: str) -> int:
    """A seed in [0, 2**31) that depends only on the pair, the vehicle and the base seed.

    Examples
    --------
    >>> pair_seed(0, "tugger-train", "a", "b") == pair_seed(0, "tugger-train", "a", "b")
    True
    >>> pair_seed(0, "tugger-train", "a", "b") != pair_seed(0, "tugger-train", "b", "a")
    True
    """
    text = json.dumps([int(base_seed), vehicle, from_station, to_station])
    return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=8).digest(), "big") & 0x7FFFFFFF


def chunk_sizes(n_tasks: int, workers: int, max_chunk: int = 8, per_worker: int = 4) -> list[int]:
    """Guided chunking: each chunk takes 1/(per_worker * workers) of what remains, at most ``max_chunk``.

    Few, large chunks while much work remains (scheduling overhead paid
    rarely), single tasks at the end (the last worker to finish waits for at
    most one plan).

    Examples
    --------
    >>> chunk_sizes(20, 2)
    [2, 2, 2, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]
    >>> sum(chunk_sizes(264, 2)), max(chunk_sizes(264, 2))
    (264, 8)
    """
    out = []
    remaining = n_tasks
    while remaining > 0:
        size = max(1, min(max_chunk, remaining // (per_worker * max(1, workers))))
        out.append(size)
        remaining -= size
    return out


# ------------------------------------------------------------------ worker side

# ------------------------------------------------------------------ backends

Chunk = list[tuple]


def _inline_results(ctx: Context, chunks: Sequence[Chunk]) -> Generator[list[dict], None, None]:
    for chunk in chunks:
        yield [plan_one(ctx, t) for t in chunk]


_START_ATTEMPTS = 3  # pools in a row whose workers all died while starting before a matrix gives up


def _stop_pool(pool, at_once: bool) -> None:
    """Shut a process pool down; ``at_once`` kills its workers first instead of waiting for their plans.

    A run that is stopped (Ctrl-C, SIGTERM) must not wait for the plans in
    flight, which may take minutes; what they would have returned is not
    journalled, and a resumed run plans them again.
    """
    if at_once:
        # ProcessPoolExecutor has no public way to stop running work before Python 3.14 (terminate_workers)
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            try:
                proc.kill()
            except (OSError, ValueError):  # already gone, or closed
                pass
    pool.shutdown(wait=True, cancel_futures=True)


def _process_results(ctx: Context, chunks: Sequence[Chunk], workers: int, allowed_failures: int,
                     on_event: Callable[[str], None] | None = None) -> Generator[list[dict], None, None]:
    import multiprocessing
    import pickle
    import tempfile
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    from .tasks import install_from_file

    pending: dict[int, Chunk] = dict(enumerate(chunks))
    failures: dict[int, int] = {}
    new_ids = itertools.count(len(chunks))
    # spawn: no fork of a process that may hold threads (a Dask client, OMPL's)
    mp = multiprocessing.get_context("spawn")
    fd, context_file = tempfile.mkstemp(prefix="trailer-planner-matrix-", suffix=".pickle")
    start_failures = 0
    try:
        with os.fdopen(fd, "wb") as fh:
            pickle.dump(ctx, fh, protocol=pickle.HIGHEST_PROTOCOL)
        while pending:
            ready = mp.RawValue("b", 0)  # set by the first worker of this pool that has its context
            pool = ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=mp,
                                       initializer=install_from_file, initargs=(context_file, ready))
            broken = False
            stopped = True  # until the loop below ends by itself: a stop, an exception, the consumer gone
            delivered = False
            try:
                with held_interrupts() as caught:  # the pool starts its workers as the chunks are submitted
                    futures = {pool.submit(run_chunk, ctx.token, chunk): i for i, chunk in pending.items()}
                if caught:
                    raise KeyboardInterrupt
                waiting = set(futures)
                while waiting:
                    done, waiting = wait(waiting, return_when=FIRST_COMPLETED)
                    for fut in done:
                        i = futures[fut]
                        try:
                            rows = fut.result()
                        except BrokenProcessPool:
                            broken = True
                            continue
                        del pending[i]
                        delivered = True
                        yield rows
                    if broken:
                        break
                stopped = False
            finally:
                _stop_pool(pool, at_once=stopped or broken)
            if not broken:
                continue
            if not delivered and not ready.value:
                # every worker died before it had its context: no plan ran, so no chunk is to blame
                start_failures += 1
                if start_failures >= _START_ATTEMPTS:
                    raise ClusterError(f"the matrix's worker processes died while starting, {start_failures} "
                                       "times in a row (out of memory? a process limit?); nothing was planned "
                                       "in them")
                continue
            start_failures = 0
            if on_event is not None:
                on_event(f"a worker process died while planning; its pool is started again and the "
                         f"{sum(len(c) for c in pending.values())} unfinished plan(s) run again")
            # a worker process died: any unfinished chunk may have been the one, so each counts a failure;
            # a chunk that keeps failing is split, and a single pair that keeps killing workers is an error row
            for i in list(pending):
                failures[i] = failures.get(i, 0) + 1
                if failures[i] <= allowed_failures:
                    continue
                chunk = pending.pop(i)
                if len(chunk) == 1:
                    yield [error_row(chunk[0], f"the worker process died {failures[i]} times running this plan")]
                    continue
                for task in chunk:
                    j = next(new_ids)
                    pending[j] = [task]
    finally:
        try:
            os.unlink(context_file)
        except OSError:
            pass


def _have_dask() -> bool:
    import importlib.util

    return importlib.util.find_spec("distributed") is not None


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


# ------------------------------------------------------------------ the API

def _grid_digest(grid: OccupancyGrid) -> str:
    h = hashlib.sha256()
    h.update(grid.values.tobytes())
    h.update(json.dumps([grid.values.shape, grid.resolution, list(grid.origin), grid.unknown_is_occupied]).encode())
    return h.hexdigest()


def _template(request: PlanRequest | Mapping | None) -> PlanRequest:
    if isinstance(request, PlanRequest):
        return request
    origin = Pose(0.0, 0.0, 0.0)  # every pair replaces start and goal
    if request is None:
        return PlanRequest(start=origin, goal=origin)
    if not isinstance(request, Mapping):
        raise ConfigError("request", type(request).__name__, "must be a PlanRequest or a mapping of its fields")
    known = ({f.name for f in fields(PlanRequest)} | FLAT_FIELDS) - {"start", "goal"}
    for key in request:
        if key not in known:
            raise ConfigError(f"request.{key}", request[key], f"unknown PlanRequest field (known: "
                              f"{', '.join(sorted(known))})")
    return PlanRequest.from_flat(start=origin, goal=origin, **dict(request))


def _vehicles(vehicles) -> tuple[Vehicle, ...]:

    if isinstance(vehicles, (Vehicle, str)):
        vehicles = [vehicles]
    out = tuple(load_vehicle(v) for v in vehicles)
    if not out:
        raise ConfigError("vehicles", [], "needs at least one vehicle")
    seen: set[str] = set()
    for v in out:
        if v.name in seen:
            raise ConfigError("vehicles", v.name, "two vehicles share this name (rows are keyed by vehicle name)")
        seen.add(v.name)
    return out


def _pairs(stations: StationSet, pairs) -> tuple[tuple[str, str], ...]:

    if pairs is None:
        n = len(stations)
        check_pair_count(n * (n - 1) if stations.pair_rule == "all" else len(stations.pairs), "stations.pairs")
        return stations.ordered_pairs()
    if not isinstance(pairs, Sequence) or isinstance(pairs, str):
        raise ConfigError("pairs", pairs, "must be a sequence of (from, to) pairs of station names")
    check_pair_count(len(pairs), "pairs")
    names = set(stations.names)
    out = []
    for k, pair in enumerate(pairs):
        try:
            a, b = pair
        except (TypeError, ValueError):
            raise ConfigError(f"pairs[{k}]", pair, "must be a (from, to) pair of station names") from None
        for end, value in (("from", a), ("to", b)):
            if not isinstance(value, str) or value not in names:
                raise ConfigError(f"pairs[{k}].{end}", value, "no such station")
        if a == b:
            raise ConfigError(f"pairs[{k}]", pair, "a pair needs two different stations")
        out.append((a, b))
    if len(set(out)) != len(out):
        raise ConfigError("pairs", pairs, "a pair is listed twice")
    return tuple(out)


def _check_goal_units(stations: StationSet, vehicles: Sequence[Vehicle]) -> None:
    for st in stations:
        where = f"stations[{st.name}].goal_unit"
        for v in vehicles:
            try:
                goal_unit_index(st.goal_unit, v.n_trailers, where)
            except ConfigError:
                raise ConfigError(where, st.goal_unit, f"vehicle {v.name} has units 0..{v.n_units - 1} only "
                                  "(0 is the tractor)") from None


def check_inputs(grid: OccupancyGrid, vehicles, stations: StationSet, request: PlanRequest | Mapping | None = None,
                 pairs: Sequence[tuple[str, str]] | None = None):
    """Validate a matrix's inputs before anything runs (what :func:`matrix` checks first).

    Returns ``(vehicles, template request, pairs)``; raises ConfigError naming
    the station or field: an unknown request field or pair station, duplicate
    vehicle names, a goal unit a vehicle lacks, a station outside the map.
    """

    if not isinstance(stations, StationSet):
        raise ConfigError("stations", type(stations).__name__, "must be a StationSet (see load_stations)")
    vehicle_list = _vehicles(vehicles)
    template = _template(request)
    from planner.sampling.tractor import PlannerName

    if template.sampling.planner not in {p.value for p in PlannerName}:
        raise ConfigError("planner", template.sampling.planner,
                          f"unknown planner (choose from {', '.join(p.value for p in PlannerName)})")
    pair_list = _pairs(stations, pairs)
    _check_goal_units(stations, vehicle_list)
    check_inside(grid, stations)
    return vehicle_list, template, pair_list


def matrix(grid: OccupancyGrid, vehicles, stations: StationSet, request: PlanRequest | Mapping | None = None,
           pairs: Sequence[tuple[str, str]] | None = None, client=None, *, workers: int | None = None,
           backend: str = "auto", journal: str | os.PathLike | None = None, resume: bool = False,
           keep_paths: bool = False, on_rows: Callable[[Sequence[MatrixRow]], None] | None = None,
           progress: bool = False, max_chunk: int = 8, allowed_failures: int = 3,
           on_event: Callable[[str], None] | None = None) -> MatrixTable:
    """Plan every (vehicle, from, to) of a station set and tabulate the outcomes.

    Parameters
    ----------
    grid : OccupancyGrid
        The map every plan runs on (sent to each worker once).
    vehicles : Vehicle, str or sequence of them
        Vehicles (or preset names / YAML paths), with distinct names.
    stations : StationSet
        From :func:`planner.matrices.stations.load_stations`.
    request : PlanRequest or mapping, optional
        The template of every plan: its ``start``/``goal`` are ignored and its
        ``seed`` is the base of every pair's seed (:func:`pair_seed`). A mapping
        gives PlanRequest fields by name.
    pairs : sequence of (from, to), optional
        Overrides the stations' pairs.
    client : dask.distributed.Client, optional
        Run on this cluster (left open).
    workers : int, optional
        Processes for a local run (default: the usable cores).
    backend : {"auto", "dask", "processes", "inline"}
        Ignored when ``client`` is given.
    journal : path, optional
        Append-only JSON-lines record of finished rows; must not exist unless ``resume``.
    resume : bool
        Read ``journal`` back and plan only the rows it lacks (and its error rows).
    keep_paths : bool
        Keep each successful row's :class:`TractorPath` (also in the journal).
    on_rows : callable, optional
        Called with each batch of new rows once they are in the journal.
    progress : bool
        A progress bar on stderr.
    max_chunk, allowed_failures : int
        Largest chunk of plans in one task; how often the process pool may lose
        a chunk's worker before the chunk is split / the pair is an error row
        (Dask uses its scheduler's ``allowed-failures``).
    on_event : callable, optional
        Called with a one-line message for what the rows do not show: a worker
        process that died while planning, whose plans run again.

    Returns
    -------
    MatrixTable
        One row per (vehicle, from, to) in a fixed order (vehicles, then the
        pairs in the stations' order), each with its plan's status, reason and
        figures; how many were planned by this call and how many resumed from
        the journal, the wall time (s), the workers and the backend.

    Raises
    ------
    ConfigError
        Unknown request fields, unknown pair stations, duplicate vehicle names,
        a goal unit a vehicle does not have, a journal for other inputs.
    """
    t0 = time.perf_counter()
    vehicle_list, template, pair_list = check_inputs(grid, vehicles, stations, request, pairs)
    if backend not in ("auto", "dask", "processes", "inline"):
        raise ConfigError("backend", backend, "must be auto, dask, processes or inline")
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise ConfigError("workers", workers, "must be an integer >= 1")
    if not (isinstance(max_chunk, int) and max_chunk >= 1):
        raise ConfigError("max_chunk", max_chunk, "must be an integer >= 1")
    if resume and journal is None:
        raise ConfigError("resume", resume, "needs a journal to resume from")

    request_dict = template.to_dict()
    for key in ("start", "goal"):
        request_dict.pop(key)
    identity = {"map": _grid_digest(grid), "vehicles": [vehicle_to_dict(v) for v in vehicle_list],
                "stations": [s.to_dict() for s in stations], "pairs": [list(p) for p in pair_list],
                "request": request_dict, "keep_paths": keep_paths}
    token = hashlib.sha256(json.dumps(identity, sort_keys=True, default=str).encode()).hexdigest()

    tasks = [(v.name, a, b, pair_seed(template.seed, v.name, a, b)) for v in vehicle_list for a, b in pair_list]
    done: dict[tuple, MatrixRow] = {}
    jr = None
    if journal is not None:

        jr = Journal(journal, token, resume=resume, meta={"vehicles": [v.name for v in vehicle_list],
                                                          "rows": len(tasks)})
        seeds = {t[:3]: t[3] for t in tasks}
        try:
            for k, rec in enumerate(jr.records):
                row = _journal_row(rec, k + 2, str(journal), seeds)  # line 1 is the header
                if row.status != ERROR:
                    done[row.key] = row
        except BaseException:
            jr.close()  # and its lock with it
            raise
    resumed = len(done)
    todo = [t for t in tasks if t[:3] not in done]

    # the grid pickles without its caches (OccupancyGrid.__getstate__): each worker rebuilds them once
    ctx = Context(token, grid, {v.name: v for v in vehicle_list}, {s.name: s for s in stations}, template,
                   keep_paths)
    own_cluster = None
    if client is not None:
        kind = "dask"
        n_workers = max(1, len(client.nthreads()))
    else:
        n_workers = workers or default_workers()
        kind = backend
        if kind == "auto":
            kind = "dask" if _have_dask() else "processes"
        if not todo:
            kind = "inline"
    sizes = chunk_sizes(len(todo), n_workers if kind != "inline" else 1, max_chunk=max_chunk)
    chunks: list[Chunk] = []
    pos = 0
    for s in sizes:
        chunks.append(todo[pos:pos + s])
        pos += s

    bar = None
    if progress:

        bar = ProgressBar(len(tasks), label="plans", done=resumed)
    planned = 0
    results: Generator[list[dict], None, None] | None = None
    quiet = contextlib.ExitStack()
    try:
        if kind == "dask":
            if not _have_dask():
                raise OptionalDependencyError("dask[distributed]", "backend='dask'")
            from .cluster import local_cluster, quiet_dask, run_chunks

            quiet.enter_context(quiet_dask())
            if client is None:
                own_cluster, client = local_cluster(n_workers)
            results = run_chunks(client, ctx, chunks, on_event)
        elif kind == "processes":
            results = _process_results(ctx, chunks, n_workers, allowed_failures, on_event)
        else:
            results = _inline_results(ctx, chunks)
        for batch in results:
            if jr is not None:
                jr.append(batch)
            rows = [MatrixRow.from_dict(r) for r in batch]
            for r in rows:
                done[r.key] = r
            planned += len(rows)
            if bar is not None:
                bar.update(len(rows), errors=sum(r.status == ERROR for r in rows))
            if on_rows is not None:
                on_rows(rows)
    finally:
        # each step even when one before it fails (a second Ctrl-C): the journal above all is closed
        with contextlib.ExitStack() as cleanup:
            cleanup.push(quiet)  # last: the cluster's shut-down is quiet too
            if own_cluster is not None:
                cleanup.callback(own_cluster.close)
                cleanup.callback(client.close)
            if jr is not None:
                cleanup.callback(jr.close)
            if bar is not None:
                cleanup.callback(bar.close)
            if results is not None:
                # at once, not when an exception's traceback lets go: cancels what still runs, frees the workers
                cleanup.callback(results.close)
    ordered = tuple(done[t[:3]] for t in tasks)
    return MatrixTable(ordered, tuple(v.name for v in vehicle_list), stations, request_dict, planned, resumed,
                       time.perf_counter() - t0, n_workers if kind != "inline" else 1, kind, len(chunks))
