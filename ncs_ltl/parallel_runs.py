# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Many independent tasks on every core (a process pool) or on a Dask cluster, with a payload shipped once.

The engine of :mod:`ncs_ltl.simulation.campaign`, on the same engines as the
abstraction's pairs (:mod:`ncs_ltl.abstraction.parallel`: the same engine names,
the same default worker count, the same ``fork`` pool, the same Dask set-up).
It differs in what a task needs: the pairs need only the scenario, a run needs
the abstraction, its plans and controllers. So the work comes as

- a ``payload`` (plain data: the abstraction, the plans) sent to each worker
  **once**: inherited through the pool initializer, or scattered to every Dask
  worker;
- ``setup(payload) -> context``, run once per worker process (it builds what is
  costly and reusable, e.g. the controllers), the context kept for the next task;
- ``task(context, chunk) -> list``: one chunk of items per task, so that the
  per-task overhead of the engine is paid per chunk, not per item.

Results come back per chunk (``on_chunk``), in any order; :func:`run_chunks`
returns them in chunk order. A task must depend on its chunk and the payload
alone, so the results do not depend on the engine or the number of workers.
"""

from __future__ import annotations

import multiprocessing
import uuid
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Sequence

from .abstraction.parallel import ENGINES, default_workers
from .errors import ClusterError

__all__ = ["ENGINES", "check_engine", "default_workers", "dask_client", "run_chunks"]

#: Seconds a Dask scheduler given by address has to answer.
CONNECT_TIMEOUT_S = 5

# Per worker process: token of the payload -> context built by its setup (a pool worker, or a Dask worker).
_CONTEXTS: dict[str, Any] = {}


def check_engine(workers: int | None, engine: str, scheduler: str | None) -> tuple[int, str]:
    """``(workers, engine)`` after the checks (one-line :class:`ClusterError`); a scheduler implies Dask."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ClusterError(f"--workers: must be a positive integer, got {workers!r}")
    if engine not in ENGINES:
        raise ClusterError(f"--engine: expected one of {', '.join(ENGINES)}, got {engine!r}")
    if scheduler is not None:
        engine = "dask"
    return (default_workers() if workers is None else workers), engine


def dask_client(scheduler: str | None, workers: int) -> tuple[Any, Any]:
    """``(client, cluster)``: a client of the scheduler at ``scheduler``, or of a new ``LocalCluster``.

    The LocalCluster has ``workers`` processes of one thread each (``cluster`` is
    None for a given scheduler). A scheduler that does not answer within
    :data:`CONNECT_TIMEOUT_S` is one line (:class:`ClusterError`).
    """
    import logging

    from distributed import Client, LocalCluster

    cluster = None
    try:
        if scheduler is None:
            # The scheduler serves HTTP even without a dashboard; on port 0 it never collides with another
            # cluster's (whose 8787 would earn a warning on stderr).
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.ERROR)
            return Client(cluster, set_as_default=False), cluster
        return Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s", set_as_default=False), None
    except (OSError, TimeoutError, ValueError) as exc:
        if cluster is not None:
            cluster.close()
        where = f"no Dask scheduler answers at {scheduler}" if scheduler else "the Dask LocalCluster did not start"
        raise ClusterError(f"--scheduler: {where} ({type(exc).__name__}: {exc})".replace("\n", " ")) from None


def run_chunks(task: Callable[[Any, Sequence[Any]], list], setup: Callable[[Any], Any], payload: Any,
               chunks: Sequence[Sequence[Any]], *, workers: int | None = None, engine: str = "process",
               scheduler: str | None = None, on_chunk: Callable[[int, list], None] | None = None,
               client: Any = None) -> list[list]:
    """``task(setup(payload), chunk)`` for every chunk, in parallel; the results in chunk order.

    Parameters
    ----------
    task, setup : callables
        Module-level functions (they are sent to the workers by reference).
    payload : object
        Picklable; sent to each worker once.
    chunks : sequence of sequences
    workers : int, optional
        Worker processes (default: every core). ``1`` with the process engine
        runs in this process.
    engine : str
        ``"process"`` or ``"dask"`` (a ``LocalCluster`` of ``workers``
        processes unless ``scheduler`` or ``client`` is given).
    scheduler : str, optional
        Dask scheduler address (implies ``"dask"``).
    on_chunk : callable, optional
        ``on_chunk(index, results)`` as each chunk finishes.
    client : distributed.Client, optional
        An open Dask client to use (and leave open).
    """
    n_workers, engine = check_engine(workers, engine, scheduler)
    if client is not None:
        engine = "dask"
    out: list[list | None] = [None] * len(chunks)

    def done(i: int, res: list) -> None:
        out[i] = res
        if on_chunk is not None:
            on_chunk(i, res)

    token = uuid.uuid4().hex[:12]
    if engine == "dask":
        _run_dask(task, setup, payload, chunks, n_workers, scheduler, client, token, done)
    elif n_workers == 1 or len(chunks) <= 1:
        ctx = setup(payload)
        for i, chunk in enumerate(chunks):
            done(i, task(ctx, chunk))
    else:
        # fork: the workers start in milliseconds, and the payload reaches each of them once, through the
        # initializer (inherited, not pickled); each builds its context there, before its first chunk.
        mp = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=min(n_workers, len(chunks)), mp_context=mp,
                                 initializer=_init_pool_worker, initargs=(setup, payload, token)) as pool:
            futures = {pool.submit(_pool_task, task, token, chunk): i for i, chunk in enumerate(chunks)}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
    return [r if r is not None else [] for r in out]


def _init_pool_worker(setup: Callable[[Any], Any], payload: Any, token: str) -> None:
    _CONTEXTS.clear()
    _CONTEXTS[token] = setup(payload)


def _pool_task(task: Callable[[Any, Sequence[Any]], list], token: str, chunk: Sequence[Any]) -> list:
    return task(_CONTEXTS[token], chunk)


def _dask_task(task: Callable[[Any, Sequence[Any]], list], setup: Callable[[Any], Any], payload: Any, token: str,
               chunk: Sequence[Any]) -> list:
    """A chunk on a Dask worker: the context is built from the scattered payload once per worker process."""
    ctx = _CONTEXTS.get(token)
    if ctx is None:
        if len(_CONTEXTS) > 4:  # a long-lived worker of a shared cluster: keep the last few campaigns only
            _CONTEXTS.clear()
        ctx = _CONTEXTS[token] = setup(payload)
    return task(ctx, chunk)


def _run_dask(task, setup, payload, chunks, n_workers: int, scheduler: str | None, client: Any, token: str,
              done: Callable[[int, list], None]) -> None:
    from distributed import as_completed as dask_completed

    own = client is None
    cluster = None
    if own:
        client, cluster = dask_client(scheduler, n_workers)
    try:
        data = client.scatter(payload, broadcast=True)
        futures = [client.submit(_dask_task, task, setup, data, token, chunk, pure=False,
                                 key=f"ncs-ltl-runs-{token}-{i}") for i, chunk in enumerate(chunks)]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in dask_completed(futures, loop=client.loop):
            done(index[fut.key], fut.result())
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
