# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The OMPL planner process: one fresh, seeded child per route, forked from a clean "zygote".

OMPL's random seed can be set only once per process, before its first random
number, and a planner's result depends on every random number drawn before it
in the process (samplers, nearest-neighbour structures and the path simplifier
each take a generator from one global sequence). So that a route depends on its
own query and seed alone, never on which other routes the same process planned
(the file must be byte-identical for any number of workers or engine), every
route is planned in its own child process:

- the **zygote** is a process that imports OMPL and draws no random number;
- for each query it forks (``os.fork()``) a child, which sets the seed of that route
  (derived from the scenario's seed and the pair, :func:`route_seed`), plans
  (:func:`~ncs_ltl.abstraction.trajectory.plan_one`), sends the waypoints back
  and leaves through ``os._exit`` (so the nanobind reference-leak report of an
  interpreter that imported OMPL never runs);
- a fork from the zygote costs a few milliseconds (measured: 4 ms with a small
  query), against about 140 ms for a fresh interpreter importing OMPL.

One zygote serves every worker of a build: it has one channel (a query pipe
and a reply pipe) per worker, forks a child per query as it arrives, and that
child answers on the worker's own channel, so routes of several workers are
planned at once while OMPL is imported once per build (about 0.14 s of CPU
saved per further worker). A build starts the zygote first (:class:`started`),
so that its OMPL import overlaps the build's own set-up, and stops it when it
ends; a process pool's workers take their channels from the parent
(:func:`zygotes`, :func:`assign`). A lone call of :func:`planner` starts one
that lives until :func:`close_all` or exit. From an ordinary process the zygote
is a ``multiprocessing`` fork child. A Dask worker is a daemonic process, and
``multiprocessing`` refuses to start children there, so there the zygote is a
separate interpreter (``python -m ncs_ltl.abstraction.planner``, one channel)
talking over its stdin and stdout; it never imports anything of the parent's
state. The parent process never imports OMPL.
"""

from __future__ import annotations

import atexit
import hashlib
import multiprocessing
import os
import subprocess
import sys
import threading
import time
from multiprocessing.connection import Connection
from typing import Any

from ..errors import SolverError

_LOCK = threading.Lock()
#: Channels to the zygote owned by this process (a build stops it when it ends); the first is this process's own.
_POOL: "list[RoutePlanner]" = []
#: In a pool worker: the parent's channel handed to it (:func:`assign`), with the worker's pid.
_ASSIGNED: "tuple[int, RoutePlanner] | None" = None


def route_seed(seed: int, i: int, j: int) -> int:
    """OMPL seed of the route of pair ``(i, j)``: a hash of ``(seed, i, j)`` in ``[1, 2^31 - 1]`` (OMPL rejects 0)."""
    digest = hashlib.sha256(f"ncs_ltl-route:{int(seed)}:{int(i)}:{int(j)}".encode()).digest()
    return 1 + int.from_bytes(digest[:4], "little") % (2**31 - 2)


class _Zygote:
    """The zygote process and its channels, one per worker (one for a separate interpreter)."""

    def __init__(self, channels: int) -> None:
        self.owner = os.getpid()
        if multiprocessing.current_process().daemon:
            # Daemonic (a Dask worker): a separate interpreter on stdin/stdout, one channel.
            self.proc: Any = subprocess.Popen(
                [sys.executable, "-m", "ncs_ltl.abstraction.planner"], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, close_fds=True)
            send = Connection(os.dup(self.proc.stdin.fileno()), readable=False)
            recv = Connection(os.dup(self.proc.stdout.fileno()), writable=False)
            self.proc.stdin.close()
            self.proc.stdout.close()
            self.handles = [RoutePlanner(self, send, recv)]
            return
        ctx = multiprocessing.get_context("fork")
        reqs = [ctx.Pipe(duplex=False) for _ in range(channels)]
        ress = [ctx.Pipe(duplex=False) for _ in range(channels)]
        self.proc = ctx.Process(target=_zygote, args=([r for r, _ in reqs], [w for _, w in ress]), daemon=True)
        self.proc.start()
        for (r, _), (_, w) in zip(reqs, ress):
            r.close()
            w.close()
        self.handles = [RoutePlanner(self, w, r) for (_, w), (r, _) in zip(reqs, ress)]

    def alive(self) -> bool:
        return self.proc is not None and self.owner == os.getpid()

    def stop(self) -> None:
        # An explicit stop: other processes forked meanwhile may hold copies of the query pipes, so the
        # zygote would not see their ends.
        owner = os.getpid() == self.owner
        if self.proc is not None and owner:
            try:
                self.handles[0].send_raw(None)
            except (OSError, BrokenPipeError, ValueError):
                pass
        for h in self.handles:
            h.close_connections()
        proc = self.proc
        if proc is None or not owner:
            return
        if isinstance(proc, subprocess.Popen):
            try:
                proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        else:
            proc.join(timeout=5.0)
            if proc.is_alive():
                proc.kill()
                proc.join()
        self.proc = None


class RoutePlanner:
    """A channel to the zygote; :meth:`plan` answers one query at a time."""

    def __init__(self, zygote: _Zygote, send: Connection, recv: Connection) -> None:
        self._zygote, self._send, self._recv = zygote, send, recv
        self._count = 0

    def alive(self) -> bool:
        return self._zygote.alive() and self._send is not None

    def send_raw(self, msg: Any) -> None:
        if self._send is None:
            raise OSError("channel closed")
        self._send.send(msg)

    def plan(self, job: Any, level: int, settings: Any, seed: int, guard_s: float) -> tuple:
        """``plan_one(job, settings, level)`` in a fresh child seeded with ``seed``.

        Returns ``(waypoints, clearance, iterations, time_s)``. Raises :class:`SolverError` when the planner
        does not answer within ``guard_s``.
        """
        self._count += 1
        tag = (os.getpid(), self._count)  # a reply left over by a process that died mid-query is skipped
        try:
            if self._send is None or self._recv is None:
                raise OSError("closed")
            self._send.send((tag, job, level, settings, int(seed)))
            deadline = time.monotonic() + guard_s
            while True:
                if not self._recv.poll(max(deadline - time.monotonic(), 0.0)):
                    self.close()
                    raise SolverError(f"route planner (OMPL) did not answer within {guard_s:.0f} s")
                got, status, payload = self._recv.recv()
                if got == tag:
                    break
        except (EOFError, OSError, BrokenPipeError):
            self.close()
            raise SolverError("route planner (OMPL) process died") from None
        if status != "ok":
            raise SolverError(f"route planner (OMPL) failed: {payload}")
        return payload

    def close_connections(self) -> None:
        for name in ("_send", "_recv"):
            conn = getattr(self, name)
            if conn is not None:
                try:
                    conn.close()
                except OSError:
                    pass
                setattr(self, name, None)

    def close(self) -> None:
        """Stop the zygote (from the process that started it; elsewhere only this channel is closed)."""
        if self._zygote.alive():
            self._zygote.stop()
        else:
            self.close_connections()


def zygotes(n: int) -> list[RoutePlanner]:
    """``n`` channels to a zygote owned by this process, started (with at least ``n`` channels) when missing.

    A process pool's workers are forked after this call and each takes one
    (:func:`assign`), so that no worker pays OMPL's import.
    """
    with _LOCK:
        live = [h for h in _POOL if h.alive()]
        if len(live) < n:
            for h in _POOL:
                h.close()
            z = _Zygote(max(n, 1))
            atexit.register(z.stop)
            live = list(z.handles)
        _POOL[:] = live
        return _POOL[:n]


def close_all() -> None:
    """Stop the zygote this process started (a build does this when it ends)."""
    with _LOCK:
        for h in _POOL:
            h.close()
        _POOL.clear()


class started:
    """``with started(n):`` -- a zygote with ``n`` channels runs for the duration of the block, then stops.

    A build starts it first, so that its OMPL import overlaps the build's own
    set-up, and stops it when it ends, so that no planner process outlives it.
    """

    def __init__(self, n: int) -> None:
        self.n = n

    def __enter__(self) -> list[RoutePlanner]:
        return zygotes(self.n) if self.n > 0 else []

    def __exit__(self, *exc) -> None:
        close_all()


def assign(z: RoutePlanner) -> None:
    """Make ``z`` (a channel of the parent's zygote, inherited by fork) this worker process's planner."""
    global _ASSIGNED
    _ASSIGNED = (os.getpid(), z)


def planner() -> RoutePlanner:
    """The planner of the calling process.

    The channel assigned to this pool worker, else this process's first channel (the zygote started at the
    first call, stopped at exit).
    """
    if _ASSIGNED is not None and _ASSIGNED[0] == os.getpid():
        return _ASSIGNED[1]
    return zygotes(1)[0]


def _zygote(recvs: "list[Connection]", sends: "list[Connection]") -> None:  # pragma: no cover - the zygote
    """Import OMPL, then fork one child per query, which answers on the query's own channel.

    Ends on a stop message or when every query pipe is closed.
    """
    import signal

    try:
        from ompl import base, geometric, util  # noqa: F401 - imported once here, used by every child
    except BaseException as exc:  # noqa: BLE001
        _drain_with_error(recvs, sends, f"{type(exc).__name__}: {exc}")
        return
    from .trajectory import plan_one

    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # the children are reaped by the kernel
    for out, (tag, job, level, settings, seed) in _queries(recvs, sends):
        t0 = time.perf_counter()
        if os.fork() != 0:
            continue
        try:
            util.RNG.setSeed(seed)  # first random number of this child's life
            util.setLogLevel(util.LOG_NONE)
            status, payload = "ok", tuple(plan_one(base, geometric, job, settings, level))
            payload = payload + (time.perf_counter() - t0,)
        except BaseException as exc:  # noqa: BLE001 - reported to the parent as one line
            status, payload = "error", f"{type(exc).__name__}: {exc}"
        try:
            out.send((tag, status, payload))
        finally:
            os._exit(0)


def _queries(recvs: "list[Connection]", sends: "list[Connection]"):  # pragma: no cover - the zygote
    """``(reply channel, query)`` for each query as it arrives on any channel.

    Until a stop message or until every query pipe is closed.
    """
    from multiprocessing.connection import wait

    open_ = list(recvs)
    while open_:
        for conn in wait(open_):
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                open_.remove(conn)
                continue
            if msg is None:  # stop
                return
            yield sends[recvs.index(conn)], msg


def _drain_with_error(recvs: "list[Connection]", sends: "list[Connection]", message: str) -> None:  # pragma: no cover
    for out, msg in _queries(recvs, sends):
        try:
            out.send((msg[0], "error", message))
        except (EOFError, OSError):
            return


if __name__ == "__main__":  # pragma: no cover - the zygote of a daemonic process (module docstring)
    _out = os.dup(1)
    os.dup2(2, 1)  # a stray print of an imported module must not corrupt the result stream
    _zygote([Connection(os.dup(0), writable=False)], [Connection(_out, readable=False)])
    sys.stdout.flush()
    os._exit(0)
