# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The node supervisor: a node whose DDS teardown hangs still exits, with the status its run earned, in bounded time.

Each case runs a small program in its own process (the supervisor forks, so the
test process itself is never forked): the "node" declares its status and then
hangs the way Fast DDS does (a busy loop holding the GIL, signals ignored).
Nothing here needs ROS.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from ncs_ltl.ros.supervisor import TEARDOWN_TIMEOUT

ROOT = Path(__file__).resolve().parents[1]

_PROGRAM = textwrap.dedent("""
    import os, signal, sys, time
    sys.path.insert(0, {root!r})
    from ncs_ltl.ros.supervisor import run_supervised

    def node(declare):
        print("child", os.getpid(), flush=True)
        mode = {mode!r}
        if mode == "hang":
            declare({status})
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            while True:  # the teardown that never ends: a busy loop, as in destroy_participant
                pass
        if mode == "crash":
            os.kill(os.getpid(), signal.SIGSEGV)
        if mode == "wait_for_sigint":
            try:
                time.sleep(60)
            except KeyboardInterrupt:
                declare(0)
                return 0
            return 9
        declare({status})
        return {status}

    sys.exit(run_supervised(node, "test-node", teardown_timeout={timeout}))
""")


def _start(mode: str, status: int = 0, timeout: float = TEARDOWN_TIMEOUT) -> subprocess.Popen:
    code = _PROGRAM.format(root=str(ROOT), mode=mode, status=status, timeout=timeout)
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _child_pid(proc: subprocess.Popen) -> int:
    line = proc.stdout.readline()
    assert line.startswith("child "), line
    return int(line.split()[1])


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.parametrize("status", [0, 3])
def test_a_hung_teardown_exits_with_the_declared_status_within_the_bound(status):
    proc = _start("hang", status)
    child = _child_pid(proc)
    t0 = time.monotonic()
    rc = proc.wait(timeout=TEARDOWN_TIMEOUT + 30)
    elapsed = time.monotonic() - t0
    err = proc.stderr.read()
    assert rc == status, err
    assert elapsed < TEARDOWN_TIMEOUT + 5, elapsed   # a failure guard; the bound itself is TEARDOWN_TIMEOUT
    assert "DDS teardown did not finish" in err and err.count("\n") == 1
    assert not _alive(child)


def test_a_clean_node_exits_at_once_with_its_status():
    proc = _start("clean", 4)
    _child_pid(proc)
    assert proc.wait(timeout=30) == 4 and proc.stderr.read() == ""


def test_sigint_reaches_the_node_once_and_a_crash_is_reported_as_a_signal():
    proc = _start("wait_for_sigint")
    child = _child_pid(proc)
    assert os.getpgid(child) == child != os.getpgid(proc.pid)    # its own group: a terminal's Ctrl-C goes via us
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 0
    crash = _start("crash")
    _child_pid(crash)
    assert crash.wait(timeout=30) == 128 + signal.SIGSEGV


def test_kill_9_of_the_supervisor_kills_the_node():
    proc = _start("hang", 0, timeout=600)
    child = _child_pid(proc)
    time.sleep(0.2)
    proc.kill()
    proc.wait(timeout=30)
    end = time.monotonic() + 10
    while _alive(child) and time.monotonic() < end:
        time.sleep(0.05)
    assert not _alive(child)   # PR_SET_PDEATHSIG: no orphan node left spinning
