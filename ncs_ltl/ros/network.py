# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""A launch-free launcher for the networked run: recorder, controller and plant as separate processes.

No ``ros2 launch`` is needed (nor installed here): each node is started as
``sys.executable -m ncs_ltl.ros.<node>_node --ros-args -p name:=value ...`` on
one ROS domain (a free one unless given) with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, its output going to
``<logdir>/<name>.log``. Whatever happens (an error, a timeout, Ctrl-C), every
process started is stopped: SIGINT first, then SIGKILL after a grace period.

- :func:`run_network`: the whole run (what ``ncs-ltl demo`` and ``ncs-ltl
  network`` call), returning a :class:`NetworkRun` with exit codes, log paths
  and the bag;
- :class:`NodeGraph`: the lower level, for tests that start, kill and restart
  single nodes.

This module sets ROS environment variables for its child processes only, and
imports nothing of ROS itself (rclpy lives in the children).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from ..errors import NcsLtlError

#: Node kind -> module run with ``python -m``.
NODES: dict[str, str] = {
    "plant": "ncs_ltl.ros.plant_node",
    "controller": "ncs_ltl.ros.controller_node",
    "recorder": "ncs_ltl.ros.recorder_node",
    "replay": "ncs_ltl.ros.replay_node",
}

_PACKAGE_ROOT = Path(__file__).resolve().parents[2]  # the folder holding ncs_ltl/, for a non-installed tree


class NetworkError(NcsLtlError, RuntimeError):
    """A node process failed, did not finish in time, or could not be started (one line)."""


def domain_in_use(domain: int, participants: int = 4) -> bool:
    """Whether a DDS participant of ``domain`` runs on this host.

    RTPS gives participant ``p`` of domain ``d`` the metatraffic unicast port
    ``7400 + 250 d + 10 + 2 p``; one of the first ``participants`` being taken
    means the domain is busy.
    """
    for p in range(participants):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            try:
                sock.bind(("", 7410 + 250 * domain + 2 * p))
            except OSError:
                return True
    return False


def free_domain_id(candidates: Iterable[int] = range(100, 230)) -> int:
    """A ROS domain id that no participant on this host uses (for runs side by side).

    The search starts at an offset given by the process id, so that runs started
    together tend to pick different domains.
    """
    ids = list(candidates)
    if not ids:
        raise NetworkError("no candidate ROS domain ids")
    start = os.getpid() % len(ids)
    for d in ids[start:] + ids[:start]:
        if not domain_in_use(d):
            return d
    raise NetworkError(f"every ROS domain id in {ids[0]}..{ids[-1]} is in use on this host")


def _ros_value(value: Any) -> str:
    """A parameter value as ``-p name:=value`` wants it (YAML: booleans lower case, paths as strings)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, str) and value == "":
        return "''"
    return str(value)


class NodeGraph:
    """Node processes on one ROS domain; :meth:`close` (or leaving the ``with`` block) leaves none running.

    Parameters
    ----------
    domain_id : int, optional
        ROS_DOMAIN_ID of every node (default: :func:`free_domain_id`).
    logdir : path
        Folder of the logs (``<name>.log``, stdout and stderr) and the nodes' working directory.
    """

    def __init__(self, domain_id: int | None = None, logdir: str | Path = ".") -> None:
        self.domain_id = free_domain_id() if domain_id is None else int(domain_id)
        if not 0 <= self.domain_id <= 232:
            raise NetworkError(f"domain_id: {self.domain_id} is not a ROS domain id (0..232)")
        self.logdir = Path(logdir).resolve()
        try:
            self.logdir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise NetworkError(f"logdir: {self.logdir}: {exc.strerror}") from None
        pythonpath = os.pathsep.join(p for p in (str(_PACKAGE_ROOT), os.environ.get("PYTHONPATH")) if p)
        self.env = {**os.environ, "ROS_DOMAIN_ID": str(self.domain_id),
                    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "PYTHONPATH": pythonpath,
                    "PYTHONUNBUFFERED": "1"}
        self.procs: dict[str, subprocess.Popen] = {}
        self.kinds: dict[str, str] = {}

    def __enter__(self) -> "NodeGraph":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def log_path(self, name: str) -> Path:
        return self.logdir / f"{name}.log"

    def start(self, name: str, kind: str, *args: str, namespace: str = "", remap: Mapping[str, str] | None = None,
              **params: Any) -> subprocess.Popen:
        """Start node ``kind`` (a key of :data:`NODES`) as process ``name`` with ``-p key:=value`` parameters.

        ``args`` go before ``--ros-args`` (the replay node's bag and ``--rate``).
        ``namespace`` puts the node (and its relative topics) under ``/namespace``;
        there the clock is the namespace's own (``/clock`` is remapped to
        ``clock``), so that systems side by side do not share one. A name already
        used by a finished process may be reused (a restart); its log is then
        appended to.
        """
        if kind not in NODES:
            raise NetworkError(f"node kind {kind!r}: not one of {', '.join(NODES)}")
        old = self.procs.get(name)
        if old is not None and old.poll() is None:
            raise NetworkError(f"node {name!r} is already running (pid {old.pid})")
        cmd = [sys.executable, "-m", NODES[kind], *map(str, args), "--ros-args"]
        rules = dict(remap or {})
        if namespace:
            rules = {"__ns": "/" + namespace.strip("/"), "/clock": "clock", **rules}
        for lhs, rhs in rules.items():
            cmd += ["-r", f"{lhs}:={rhs}"]
        for key, value in params.items():
            cmd += ["-p", f"{key}:={_ros_value(value)}"]
        with open(self.log_path(name), "a" if old is not None else "w") as log:
            try:
                proc = subprocess.Popen(cmd, env=self.env, cwd=self.logdir, stdout=log, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL)
            except OSError as exc:
                raise NetworkError(f"cannot start {name}: {exc.strerror}") from None
        self.procs[name], self.kinds[name] = proc, kind
        return proc

    def start_command(self, name: str, kind: str, ros_args: Sequence[str]) -> subprocess.Popen:
        """Start node ``kind`` as process ``name`` with a ready-made argument list (a launch file's, say)."""
        if kind not in NODES:
            raise NetworkError(f"node kind {kind!r}: not one of {', '.join(NODES)}")
        with open(self.log_path(name), "w") as log:
            try:
                proc = subprocess.Popen([sys.executable, "-m", NODES[kind], *map(str, ros_args)], env=self.env,
                                        cwd=self.logdir, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            except OSError as exc:
                raise NetworkError(f"cannot start {name}: {exc.strerror}") from None
        self.procs[name], self.kinds[name] = proc, kind
        return proc

    def log(self, name: str, tail: int = 3000) -> str:
        """The last ``tail`` characters of a node's log ('' if it has none)."""
        try:
            return self.log_path(name).read_text(errors="replace")[-tail:]
        except OSError:
            return ""

    def last_error(self, name: str) -> str:
        """The node's last ``error`` line (or its last line), for one-line messages."""
        lines = [ln.strip() for ln in self.log(name, 20000).splitlines() if ln.strip()]
        for ln in reversed(lines):
            if "error" in ln.lower():
                return ln
        return lines[-1] if lines else "no output"

    def running(self, name: str) -> bool:
        p = self.procs.get(name)
        return p is not None and p.poll() is None

    def wait(self, name: str, timeout: float) -> int:
        """Exit code of ``name``; :class:`NetworkError` if it is still running after ``timeout`` seconds."""
        try:
            return int(self.procs[name].wait(timeout=max(0.0, timeout)))
        except KeyError:
            raise NetworkError(f"no node named {name!r} was started") from None
        except subprocess.TimeoutExpired:
            raise NetworkError(f"{name} did not finish within {timeout:g} s (log: {self.log_path(name)})") from None

    def kill(self, name: str, sig: int = signal.SIGKILL) -> int:
        """Send ``sig`` (default SIGKILL: a crash) to ``name`` and return its exit code."""
        proc = self.procs[name]
        if proc.poll() is None:
            proc.send_signal(sig)
        return int(proc.wait(timeout=30))

    def close(self, grace: float = 10.0) -> dict[str, int]:
        """Stop every process still running (SIGINT, then SIGKILL after ``grace`` s); their exit codes."""
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        for p in self.procs.values():
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        return {n: int(p.returncode) for n, p in self.procs.items()}


@dataclass(frozen=True)
class NetworkRun:
    """What :func:`run_network` started and how it ended.

    Attributes
    ----------
    bag : Path
        The bag folder the recorder wrote.
    logdir : Path
        Folder of the logs.
    domain_id : int
        The ROS domain the nodes ran on.
    exit_codes : dict
        ``{"recorder": rc, "controller": rc, "plant": rc}`` (0 = done; 2 = a node's own error;
        3 = the plant gave up after ``max_resends``).
    logs : dict
        Node name -> its log file.
    wall_time_s : float
        From starting the first process to the last one's exit.
    """

    bag: Path
    logdir: Path
    domain_id: int
    exit_codes: dict[str, int]
    logs: dict[str, Path]
    wall_time_s: float
    commands: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(rc == 0 for rc in self.exit_codes.values())


#: Seconds the controller and recorder get to finish after a plant that failed (it may never announce 'done').
FAILED_PLANT_GRACE = 5.0


def _supervise(graph: NodeGraph, deadline: float) -> tuple[dict[str, int], str | None]:
    """Wait for the three nodes; never wait out the whole timeout for a run that has already failed.

    The controller and the recorder end when the plant announces the end of the
    run. A node that dies early (a bad parameter, a crash) therefore stops the
    run at once, and a plant that exited with an error leaves the other two
    :data:`FAILED_PLANT_GRACE` seconds (to close the bag) before they are stopped.
    Returns the exit codes and the node that failed first (None when all ended well).
    """
    names = ("plant", "controller", "recorder")
    plant_failed_at: float | None = None
    first: str | None = None
    while True:
        codes = {n: graph.procs[n].poll() for n in names}
        if first is None:
            first = next((n for n in names if codes[n] not in (None, 0)), None)
        if all(c is not None for c in codes.values()):
            return {n: int(c) for n, c in codes.items()}, first  # type: ignore[arg-type]
        now = time.monotonic()
        if first in ("controller", "recorder") and codes["plant"] is None:
            return graph.close(), first
        if first == "plant" and plant_failed_at is None:
            plant_failed_at = now
        if plant_failed_at is not None and now - plant_failed_at > FAILED_PLANT_GRACE:
            return graph.close(), first
        if now > deadline:
            running = [n for n in names if codes[n] is None]
            graph.close()
            raise NetworkError(f"{running[0]} did not finish within the run's timeout "
                               f"(log: {graph.log_path(running[0])})")
        time.sleep(0.02)


def run_network(abstraction_path: str | Path, formula: str = "phi1", *, bag: str | Path, steps: int = 800,
                seed: int = 0, disturbance: str = "uniform", time_scale: float = 0.0, domain_id: int | None = None,
                logdir: str | Path | None = None, overwrite: bool = False,
                extra_params: Mapping[str, Mapping[str, Any]] | None = None, timeout: float = 300.0,
                check: bool = True, namespace: str = "", key_file: str | Path | None = None) -> NetworkRun:
    """Run recorder, controller and plant as three processes until the plant's last step, then collect them.

    Parameters
    ----------
    abstraction_path : path
        Abstraction file (``ncs-ltl abstract``); the scenario stored in it is simulated.
    formula : str
        LTL formula (Spot syntax) or ``phi1``/``phi2``/``phi3``.
    bag : path
        Bag folder to record (must not exist unless ``overwrite``).
    steps, seed, disturbance, time_scale
        The plant's parameters of the same names (``time_scale`` 0 = lockstep).
    domain_id : int, optional
        ROS domain (default: a free one).
    logdir : path, optional
        Where the logs go (default: ``<bag>_logs`` beside the bag).
    overwrite : bool
        Replace an existing bag folder.
    extra_params : mapping, optional
        More parameters per node: ``{"plant": {"packet_timeout": 0.1}, "controller": {...}, "recorder": {...}}``.
    namespace : str
        Run the three nodes under ``/namespace`` (topics ``/namespace/ncs/...``, clock ``/namespace/clock``).
    key_file : path, optional
        Shared key file: the plant, the controller and the recorder authenticate every message.
    timeout : float
        Seconds for the whole run; past it every node is stopped and :class:`NetworkError` raised.
    check : bool
        Raise :class:`NetworkError` (naming the node and its last error line) when a node exits non-zero.

    Returns
    -------
    NetworkRun
    """
    abstraction = Path(abstraction_path).expanduser().resolve()
    if not abstraction.is_file():
        raise NetworkError(f"abstraction: {abstraction}: no such file")
    bag = Path(bag).expanduser().resolve()
    logdir = Path(logdir).expanduser().resolve() if logdir is not None else bag.parent / f"{bag.name}_logs"
    extra = {k: dict(v) for k, v in (extra_params or {}).items()}
    unknown = set(extra) - {"plant", "controller", "recorder"}
    if unknown:
        raise NetworkError(f"extra_params: unknown node {sorted(unknown)[0]!r} (plant, controller, recorder)")
    keyed = {"key_file": Path(key_file).expanduser().resolve()} if key_file else {}
    params = {
        "recorder": {"bag": bag, "overwrite": overwrite, "use_sim_time": True, **keyed, **extra.get("recorder", {})},
        "controller": {"abstraction": abstraction, "formula": formula, "use_sim_time": True, **keyed,
                       **extra.get("controller", {})},
        "plant": {"abstraction": abstraction, "steps": steps, "seed": seed, "disturbance": disturbance,
                  "time_scale": float(time_scale), "formula": formula, **keyed, **extra.get("plant", {})},
    }
    t0 = time.monotonic()
    graph = NodeGraph(domain_id, logdir)
    try:
        for name in ("recorder", "controller", "plant"):
            graph.start(name, name, namespace=namespace, **params[name])
        codes, first_failed = _supervise(graph, t0 + timeout)
    except KeyboardInterrupt:
        graph.close()
        raise
    finally:
        graph.close()
    run = NetworkRun(bag=bag, logdir=graph.logdir, domain_id=graph.domain_id,
                     exit_codes={n: codes[n] for n in ("recorder", "controller", "plant")},
                     logs={n: graph.log_path(n) for n in ("recorder", "controller", "plant")},
                     wall_time_s=time.monotonic() - t0,
                     commands={n: tuple(p.args) for n, p in graph.procs.items()})  # type: ignore[arg-type]
    if check and first_failed is not None:
        raise NetworkError(f"{first_failed} exited with {codes[first_failed]}: {graph.last_error(first_failed)} "
                           f"(log: {graph.log_path(first_failed)})")
    return run
