"""Running a matrix's chunks on Dask (the optional ``cluster`` extra: ``dask[distributed]``).

Imported only when a matrix runs on Dask, so ``distributed`` is needed only
then. The job's context (map, vehicles, stations, request template) travels
in a worker plugin: the scheduler keeps it and hands it to every worker when
it joins, a worker that replaces a dead one included, so each worker gets it
once and no task carries it.
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Generator, Sequence

from distributed import Client, LocalCluster, as_completed
from distributed.diagnostics.plugin import WorkerPlugin
from distributed.scheduler import KilledWorker

from . import matrixtasks
from .errors import ConfigError

__all__ = ["MatrixPlugin", "connect", "local_cluster", "run_chunks"]


class MatrixPlugin(WorkerPlugin):
    """Installs one matrix's context in each worker process (see :func:`planner.matrixtasks.install`)."""

    def __init__(self, context):
        self.context = context

    def setup(self, worker):
        matrixtasks.install(self.context)

    def teardown(self, worker):
        matrixtasks.CONTEXTS.pop(self.context.token, None)


def local_cluster(workers: int) -> tuple[LocalCluster, Client]:
    """A local cluster of ``workers`` single-thread worker processes (each restarted by its nanny if it dies)."""
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return cluster, Client(cluster)


def connect(address: str, timeout: float) -> Client:
    """A client of the scheduler at ``address``; a ConfigError naming it when it cannot be reached in ``timeout`` s."""
    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError("--scheduler", address, f"cannot reach the scheduler within {timeout:g} s "
                          f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else 'no answer'})") from None


def run_chunks(client: Client, ctx, chunks: Sequence[list]) -> Generator[list[dict], None, None]:
    """Submit every chunk, and yield each chunk's rows as it completes (in completion order).

    A chunk whose workers died more often than the scheduler allows
    (``KilledWorker``) is submitted again pair by pair, so that only a pair
    that keeps killing its worker becomes an error row.
    """
    name = matrixtasks.plugin_name(ctx.token)
    client.register_plugin(MatrixPlugin(ctx), name=name)
    run = f"{name}-{uuid.uuid4().hex[:8]}"  # task keys unique to this call: a resumed run's chunks differ
    futures = []
    try:
        index = {}
        for i, chunk in enumerate(chunks):
            fut = client.submit(matrixtasks.run_chunk, ctx.token, chunk, key=f"{run}-{i}", pure=False)
            index[fut.key] = chunk
            futures.append(fut)
        ac = as_completed(futures)
        for fut in ac:
            chunk = index[fut.key]
            try:
                rows = fut.result()
            except KilledWorker as exc:
                if len(chunk) > 1:
                    for k, task in enumerate(chunk):
                        single = client.submit(matrixtasks.run_chunk, ctx.token, [task], key=f"{fut.key}-{k}",
                                               pure=False)
                        index[single.key] = [task]
                        futures.append(single)
                        ac.add(single)
                    continue
                rows = [matrixtasks.error_row(chunk[0], f"KilledWorker: {exc}")]
            except Exception as exc:  # e.g. a task lost with its cluster: the pairs are error rows
                rows = [matrixtasks.error_row(t, f"{type(exc).__name__}: {exc}") for t in chunk]
            yield rows
    finally:
        for fut in futures:
            if not fut.done():
                fut.cancel()
        try:
            client.unregister_worker_plugin(name)
        except Exception:  # a cluster that is going away cannot be told, and holds nothing of ours after
            pass
