# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""A node process that always exits: a tiny supervisor around the node, against the DDS teardown hang.

The hang (seen on this machine, Fast DDS 2.14.5 of the ROS 2 Jazzy wheels): a node
whose run was over ("run over at k = 800") spun at 100 % CPU forever in
``Node.destroy_node`` -> ``rcl_node_fini`` -> ``rmw_destroy_node`` ->
``rmw_fastrtps_shared_cpp::destroy_participant`` -> ``DomainParticipant::set_listener``
(a busy wait), while a Fast DDS receive thread was blocked in
``MyRTPSParticipantListener::onWriterDiscovery`` on a peer that was leaving at the
same moment. The main thread holds the GIL throughout, so no Python thread, timer
or signal handler of that process can ever run again: the process cannot rescue
itself, and ``faulthandler.dump_traceback_later(exit=True)`` (which can) exits with
status 1, the wrong status for a run that succeeded.

So :func:`run_supervised` forks before ``rclpy.init`` (rclpy may be imported, but
no DDS thread exists yet):

- the **child** runs the node. When its work is done, and *before* the DDS
  teardown, it declares its exit status on a pipe, then tears down and exits;
- the **parent** does nothing but wait. It forwards SIGINT, SIGTERM and SIGHUP
  to the child (which runs in its own process group, so that a Ctrl-C typed in a
  terminal, which goes to the terminal's foreground group, reaches the node
  exactly once: through the parent); when the child has declared its status but
  has not exited :data:`TEARDOWN_TIMEOUT` seconds later, the parent SIGKILLs it and
  exits with the declared status;
- the child dies with the parent (``PR_SET_PDEATHSIG``): ``kill -9`` of the node's
  process id is still a crash of the node, and never leaves an orphan.

Bound: a node exits at most :data:`TEARDOWN_TIMEOUT` (3 s) after its work is
done, with the status that work earned. A child that dies without declaring (a
crash, a signal) makes the parent exit as the shell reports it (``128 + signal``).
On systems without ``fork`` (or with ``NCS_LTL_NO_SUPERVISOR=1``) the node runs
in-process, unsupervised.

This module imports nothing of ROS.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from typing import Callable

#: Seconds a node may take, after declaring its exit status, to tear DDS down before it is killed.
TEARDOWN_TIMEOUT = 3.0

#: Signals the supervisor forwards to the node.
FORWARDED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

Declare = Callable[[int], None]


def _die_with_parent(parent: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux); exit if it is already gone."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):  # pragma: no cover - not Linux: the orphan case is not covered there
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _exit_code(wait_status: int) -> int:
    code = os.waitstatus_to_exitcode(wait_status)
    return code if code >= 0 else 128 - code  # killed by signal s: 128 + s, as a shell reports it


def run_supervised(child: Callable[[Declare], int], prog: str = "node",
                   teardown_timeout: float = TEARDOWN_TIMEOUT) -> int:
    """Run ``child(declare)`` in a forked, supervised process and return the exit status it earned.

    ``child`` must call ``declare(status)`` once its work is done and before it
    tears DDS down (later calls are ignored), and return its exit status; see the
    module docstring for what the parent does meanwhile.
    """
    if not hasattr(os, "fork") or os.environ.get("NCS_LTL_NO_SUPERVISOR") == "1":
        return child(lambda status: None)
    sys.stdout.flush()
    sys.stderr.flush()
    read_fd, write_fd = os.pipe()
    parent = os.getpid()
    # Signals wait (blocked) across the fork: the parent forwards them once its handlers are in place.
    signal.pthread_sigmask(signal.SIG_BLOCK, FORWARDED)
    pid = os.fork()
    if pid == 0:  # ---------------------------------------------------------------- the node
        os.close(read_fd)
        try:
            os.setpgid(0, 0)
        except OSError:  # pragma: no cover - already a group leader
            pass
        _die_with_parent(parent)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, FORWARDED)
        declared = False

        def declare(status: int) -> None:
            nonlocal declared
            if not declared:
                declared = True
                try:
                    os.write(write_fd, bytes([int(status) & 0xFF]))
                except OSError:  # pragma: no cover - the parent is gone (and so will we be)
                    pass

        status = 1
        try:
            status = int(child(declare))
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else 1
        except KeyboardInterrupt:
            status = 0
        except BaseException:  # noqa: BLE001 - a bug: shown, then the process still exits
            import traceback

            traceback.print_exc()
            status = 1
        finally:
            declare(status)
            try:
                sys.stdout.flush()
                sys.stderr.flush()
            finally:
                os._exit(status)  # no interpreter finalisation: DDS objects are not torn down twice
    # -------------------------------------------------------------------- the supervisor
    os.close(write_fd)
    try:
        os.setpgid(pid, pid)  # also here, against the race with the child's own call
    except OSError:
        pass

    def forward(sig: int, _frame: object) -> None:
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass

    previous = {sig: signal.signal(sig, forward) for sig in FORWARDED}
    signal.pthread_sigmask(signal.SIG_UNBLOCK, FORWARDED)
    try:
        declared: int | None = None
        while True:
            try:
                data = os.read(read_fd, 1)
            except InterruptedError:  # pragma: no cover - PEP 475 retries; kept for clarity
                continue
            if data:
                declared = data[0]
            break  # the status, or EOF: the child is gone without declaring one
        deadline = time.monotonic() + teardown_timeout
        while True:
            done, wait_status = os.waitpid(pid, os.WNOHANG)
            if done:
                return declared if declared is not None else _exit_code(wait_status)
            if declared is None:
                _, wait_status = os.waitpid(pid, 0)
                return _exit_code(wait_status)
            if time.monotonic() > deadline:
                print(f"{prog}: DDS teardown did not finish within {teardown_timeout:g} s after the run "
                      f"(a known Fast DDS hang): stopped; exit status {declared} as the run earned",
                      file=sys.stderr, flush=True)
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return declared
            time.sleep(0.02)
    finally:
        os.close(read_fd)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
