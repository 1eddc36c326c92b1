# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Pairs in parallel: on every core (a process pool, the default), or on a Dask cluster.

Every unordered pair ``{i, j}`` is one task,
:func:`~ncs_ltl.abstraction.build.analyse_pairs` (the route, shared by both
directions, then per direction the pace, nominal, tube LPs and checks), the
longest first. A task depends on the scenario, its pair and the targets' stay
sets alone: its route is planned in a fresh child seeded from ``(seed, i, j)``
(:mod:`~ncs_ltl.abstraction.planner`) and its LPs are deterministic. So the
results, gathered in pair order, make the same file for any number of workers
and any engine.

Engines:

- ``workers == 1``: in this process, one pair after the other.
- ``engine="process"`` (the default, ``workers`` = every core): a
  ``concurrent.futures.ProcessPoolExecutor`` with the ``fork`` start method, so
  the workers start in milliseconds with the scenario, its tube shape and its
  clearance grid already in memory (the parent builds them before forking), and
  each with one of the planner zygotes the build started before forking.
- ``engine="dask"``: Dask distributed. With ``scheduler`` (``tcp://host:8786``)
  the tasks go to that cluster; without, to a ``LocalCluster`` of ``workers``
  processes with one thread each, closed after the build. The scenario mapping
  travels with each task (a few kilobytes) and each worker builds its own
  context once. Dask workers are daemonic, so their planner zygote is a separate
  interpreter (see :mod:`~ncs_ltl.abstraction.planner`).

Progress is reported as tasks finish (``on_result``), in any order; the result
list is always in pair order.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable, Sequence

import numpy as np

from ..config import Scenario
from ..errors import ClusterError
from .system import Transition

#: Engines of :func:`run_pairs`.
ENGINES = ("process", "dask")


def default_workers() -> int:
    """Every core this process may run on."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # pragma: no cover - not Linux
        return max(os.cpu_count() or 1, 1)


def run_pairs(scenario: Scenario, pairs: Sequence[tuple[int, int]],
              terminals: Sequence[tuple[np.ndarray, np.ndarray] | None], *, workers: int | None = None,
              engine: str = "process", scheduler: str | None = None,
              on_result: Callable[[Transition], None] | None = None) -> list[Transition]:
    """``analyse_pair`` for every pair, in parallel; results in the order of ``pairs``.

    Parameters
    ----------
    scenario : Scenario
    pairs : sequence of (i, j)
    terminals : sequence
        Per region, the H-representation of its inner stay set, or None.
    workers : int, optional
        Worker processes (default :func:`default_workers`; for a given Dask
        scheduler, the cluster decides and this is ignored).
    engine : str
        ``"process"`` or ``"dask"``; a ``scheduler`` implies ``"dask"``.
    scheduler : str, optional
        Dask scheduler address.
    on_result : callable, optional
        Called with each :class:`Transition` as it arrives.
    """
    from .build import analyse_pairs, pair_context

    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ClusterError(f"workers: must be a positive integer, got {workers!r}")
    if engine not in ENGINES:
        raise ClusterError(f"engine: expected one of {', '.join(ENGINES)}, got {engine!r}")
    if scheduler is not None:
        engine = "dask"
    n_workers = default_workers() if workers is None else workers
    tasks = _tasks(scenario, pairs, terminals)
    out: list[Transition | None] = [None] * len(pairs)

    def done(ks: Sequence[int], trs: Sequence[Transition]) -> None:
        for k, tr in zip(ks, trs):
            out[k] = tr
            if on_result is not None:
                on_result(tr)

    if engine == "dask":
        _run_dask(scenario, tasks, n_workers, scheduler, done)
    elif n_workers == 1 or len(tasks) <= 1:
        for ks, (i, j, dirs, terms) in tasks:
            done(ks, analyse_pairs(scenario, i, j, dirs, terms))
    else:
        from .planner import zygotes

        pair_context(scenario)  # built before the fork: the workers inherit it
        k = min(n_workers, len(tasks))
        zygotes(k)  # one planner per worker, already started by the build (planner.started)
        ctx = multiprocessing.get_context("fork")
        counter = ctx.Value("i", 0)
        with ProcessPoolExecutor(max_workers=k, mp_context=ctx, initializer=_init_worker,
                                 initargs=(counter,)) as pool:
            futures = {pool.submit(_pool_task, *task): ks for ks, task in tasks}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
    return [tr for tr in out if tr is not None]


def _tasks(scenario: Scenario, pairs: Sequence[tuple[int, int]],
           terminals: Sequence[tuple[np.ndarray, np.ndarray] | None]) -> list:
    """One task per unordered pair (both directions share their routes), the longest first.

    Each task is ``(indices into pairs, (i, j, directions, their terminals))``. The
    order only balances the load (a long pair started last would leave the other
    workers idle): the distance between the regions' centres estimates a pair's
    work. Results go back to their places in ``pairs``.
    """
    groups: dict[tuple[int, int], list[int]] = {}
    for k, (i, j) in enumerate(pairs):
        groups.setdefault((min(i, j), max(i, j)), []).append(k)
    centres = [r.polytope.chebyshev[0] for r in scenario.regions]
    tasks = []
    for (a, b), ks in groups.items():
        dirs = [tuple(pairs[k]) for k in ks]
        tasks.append((ks, (a, b, dirs, [terminals[d[1]] for d in dirs])))
    return sorted(tasks, key=lambda t: -float(np.linalg.norm(centres[t[1][0]] - centres[t[1][1]])))


def _init_worker(counter) -> None:
    """A pool worker takes the next of the parent's zygotes (inherited by fork) as its planner."""
    from . import planner as pl

    with counter.get_lock():
        idx = counter.value
        counter.value += 1
    pl.assign(pl._POOL[idx])


def _pool_task(i: int, j: int, dirs, terms) -> list[Transition]:
    """An unordered pair in a forked pool worker, on the context the parent built before forking."""
    from .build import _CONTEXTS, analyse_pairs

    (ctx,) = _CONTEXTS.values()
    return analyse_pairs(ctx.scenario, i, j, dirs, terms)


def _dask_task(raw: dict, i: int, j: int, dirs, terms) -> list[Transition]:
    """An unordered pair on a Dask worker: the scenario is rebuilt from its mapping once per worker."""
    from .build import analyse_pairs

    return analyse_pairs(raw, i, j, dirs, terms)


def _run_dask(scenario: Scenario, tasks, n_workers: int, scheduler: str | None,
              done: Callable[[Sequence[int], Sequence[Transition]], None]) -> None:
    import logging

    from distributed import Client, LocalCluster
    from distributed import as_completed as dask_completed

    cluster = None
    try:
        if scheduler is None:
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
            client = Client(cluster, set_as_default=False)
        else:
            client = Client(scheduler, timeout="5s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        if cluster is not None:
            cluster.close()
        where = f"no Dask scheduler answers at {scheduler}" if scheduler else "the Dask LocalCluster did not start"
        raise ClusterError(f"--scheduler: {where} ({type(exc).__name__}: {exc})".replace("\n", " ")) from None
    try:
        import uuid

        tag = uuid.uuid4().hex[:12]  # task keys unique on a shared cluster
        raw = client.scatter(scenario.raw, broadcast=True)
        futures = [client.submit(_dask_task, raw, *task, pure=False, key=f"ncs-ltl-pair-{tag}-{k}")
                   for k, (_, task) in enumerate(tasks)]
        index = {f.key: tasks[k][0] for k, f in enumerate(futures)}
        for fut in dask_completed(futures, loop=client.loop):
            done(index[fut.key], fut.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
