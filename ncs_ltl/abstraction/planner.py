"""The OMPL planner process: one fresh, seeded child per route, forked from a clean "zygote".

OMPL's random seed can be set only once per process, before its first random
number, and a planner's result depends on every random number drawn before it
in the process (samplers, nearest-neighbour structures and the path simplifier
each take a generator from one global sequence). So that a route depends on its
own query and seed alone, never on which other routes the same process planned
(the file must be byte-identical for any number of workers or engine), every
route is planned in its own child process:

- the **zygote** is a process that imports OMPL and draws no random number;
- for each query it ``os.fork()``\\ s a child, which sets the seed of that route
  (derived from the scenario's seed and the pair, :func:`route_seed`), plans
  (:func:`~ncs_ltl.abstraction.trajectory.plan_one`), sends the waypoints back
  and leaves through ``os._exit`` (so the nanobind reference-leak report of an
  interpreter that imported OMPL never runs);
- a fork from the zygote costs a few milliseconds (measured: 4 ms with a small
  query), against about 140 ms for a fresh interpreter importing OMPL.

A build starts its zygotes first (:class:`started`), so that their OMPL imports
overlap its own set-up, and stops them when it ends; a process pool's workers
take theirs from the parent (:func:`zygotes`, :func:`assign`). A lone call of
:func:`planner` starts one that lives until :func:`close_all` or exit. From an ordinary
process a zygote is a ``multiprocessing`` fork child. A Dask worker is a
daemonic process, and ``multiprocessing`` refuses to start children there, so
there the zygote is a separate interpreter (``python -m
ncs_ltl.abstraction.planner``) talking over its stdin and stdout; it never
imports anything of the parent's state. The parent process never imports OMPL.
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
#: Zygotes owned by this process (a build stops them when it ends); the first is this process's own planner.
_POOL: "list[RoutePlanner]" = []
#: In a pool worker: the parent's zygote handed to it (:func:`assign`), with the worker's pid.
_ASSIGNED: "tuple[int, RoutePlanner] | None" = None


def route_seed(seed: int, i: int, j: int) -> int:
    """OMPL seed of the route of pair ``(i, j)``: a hash of ``(seed, i, j)`` in ``[1, 2^31 - 1]`` (OMPL rejects 0)."""
    digest = hashlib.sha256(f"ncs_ltl-route:{int(seed)}:{int(i)}:{int(j)}".encode()).digest()
    return 1 + int.from_bytes(digest[:4], "little") % (2**31 - 2)


class RoutePlanner:
    """A handle on one zygote process; :meth:`plan` answers one query at a time."""

    def __init__(self) -> None:
        self._pid_owner = os.getpid()
        if multiprocessing.current_process().daemon:
            # Daemonic (a Dask worker): a separate interpreter on stdin/stdout.
            self._proc: Any = subprocess.Popen(
                [sys.executable, "-m", "ncs_ltl.abstraction.planner"], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, close_fds=True)
            self._send = Connection(os.dup(self._proc.stdin.fileno()), readable=False)
            self._recv = Connection(os.dup(self._proc.stdout.fileno()), writable=False)
            self._proc.stdin.close()
            self._proc.stdout.close()
        else:
            ctx = multiprocessing.get_context("fork")
            req_r, req_w = ctx.Pipe(duplex=False)
            res_r, res_w = ctx.Pipe(duplex=False)
            self._proc = ctx.Process(target=_zygote, args=(req_r, res_w), daemon=True)
            self._proc.start()
            req_r.close()
            res_w.close()
            self._send, self._recv = req_w, res_r
        self._count = 0

    def alive(self) -> bool:
        return self._proc is not None and self._pid_owner == os.getpid()

    def plan(self, job: Any, level: int, settings: Any, seed: int, guard_s: float) -> tuple:
        """``plan_one(job, settings, level)`` in a fresh child seeded with ``seed``: ``(waypoints, clearance,
        iterations, time_s)``. Raises :class:`SolverError` when the planner does not answer within ``guard_s``."""
        self._count += 1
        tag = (os.getpid(), self._count)  # a reply left over by a process that died mid-query is skipped
        try:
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

    def close(self) -> None:
        # An explicit stop: other processes forked meanwhile may hold copies of the query pipe, so the
        # zygote would not see its end.
        if getattr(self, "_proc", None) is not None and os.getpid() == self._pid_owner:
            try:
                self._send.send(None)
            except (OSError, BrokenPipeError, ValueError):
                pass
        for conn in (getattr(self, "_send", None), getattr(self, "_recv", None)):
            if conn is not None:
                try:
                    conn.close()
                except OSError:
                    pass
        proc = getattr(self, "_proc", None)
        if proc is None or os.getpid() != self._pid_owner:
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
        self._proc = None


def zygotes(n: int) -> list[RoutePlanner]:
    """``n`` zygotes owned by this process, started when missing.

    A process pool's workers are forked after this call and each takes one
    (:func:`assign`), so that no worker pays OMPL's import.
    """
    with _LOCK:
        _POOL[:] = [z for z in _POOL if z.alive()]
        while len(_POOL) < n:
            z = RoutePlanner()
            atexit.register(z.close)
            _POOL.append(z)
        return _POOL[:n]


def close_all() -> None:
    """Stop every zygote this process started (a build does this when it ends)."""
    with _LOCK:
        for z in _POOL:
            if z.alive():
                z.close()
        _POOL.clear()


class started:
    """``with started(n):`` -- ``n`` zygotes run for the duration of the block, then stop.

    A build starts them first, so that their OMPL imports overlap its own set-up,
    and stops them when it ends, so that no planner process outlives it.
    """

    def __init__(self, n: int) -> None:
        self.n = n

    def __enter__(self) -> list[RoutePlanner]:
        return zygotes(self.n) if self.n > 0 else []

    def __exit__(self, *exc) -> None:
        close_all()


def assign(z: RoutePlanner) -> None:
    """Make ``z`` (a zygote of the parent, inherited by fork) this worker process's planner."""
    global _ASSIGNED
    _ASSIGNED = (os.getpid(), z)


def planner() -> RoutePlanner:
    """This process's planner: the zygote assigned to this pool worker, else this process's first zygote
    (started at the first call, stopped at exit)."""
    if _ASSIGNED is not None and _ASSIGNED[0] == os.getpid():
        return _ASSIGNED[1]
    return zygotes(1)[0]


def _zygote(recv: Connection, send: Connection) -> None:  # pragma: no cover - runs in the zygote
    """Import OMPL, then fork one child per query; ends when the query pipe closes."""
    try:
        from ompl import base, geometric, util  # noqa: F401 - imported once here, used by every child
    except BaseException as exc:  # noqa: BLE001
        _drain_with_error(recv, send, f"{type(exc).__name__}: {exc}")
        return
    from .trajectory import plan_one

    while True:
        try:
            msg = recv.recv()
        except (EOFError, OSError):
            return
        if msg is None:  # stop
            return
        tag, job, level, settings, seed = msg
        r, w = os.pipe()
        t0 = time.perf_counter()
        pid = os.fork()
        if pid == 0:
            os.close(r)
            out = Connection(w, readable=False)
            try:
                util.RNG.setSeed(seed)  # first random number of this child's life
                util.setLogLevel(util.LOG_NONE)
                result = ("ok", plan_one(base, geometric, job, settings, level))
            except BaseException as exc:  # noqa: BLE001 - reported to the parent as one line
                result = ("error", f"{type(exc).__name__}: {exc}")
            try:
                out.send(result)
            finally:
                os._exit(0)
        os.close(w)
        inp = Connection(r, writable=False)
        try:
            status, payload = inp.recv()
        except (EOFError, OSError):
            status, payload = "error", "the planning child died"
        inp.close()
        os.waitpid(pid, 0)
        if status == "ok":
            payload = tuple(payload) + (time.perf_counter() - t0,)
        try:
            send.send((tag, status, payload))
        except (OSError, BrokenPipeError):
            return


def _drain_with_error(recv: Connection, send: Connection, message: str) -> None:  # pragma: no cover
    while True:
        try:
            msg = recv.recv()
            if msg is None:
                return
            send.send((msg[0], "error", message))
        except (EOFError, OSError):
            return


if __name__ == "__main__":  # pragma: no cover - the zygote of a daemonic process (module docstring)
    _out = os.dup(1)
    os.dup2(2, 1)  # a stray print of an imported module must not corrupt the result stream
    _zygote(Connection(os.dup(0), writable=False), Connection(_out, readable=False))
    sys.stdout.flush()
    os._exit(0)
