# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""What every node shares: typed parameters, the supervised main(), announcements, the bounded end.

- :class:`NcsNode`: the base of the four nodes. It declares the node's
  :class:`~ncs_ltl.ros.params.Param` table with typed ROS descriptors (ranges,
  ``read_only`` for what cannot change at run time, the constraints in words),
  refuses unknown parameter names, and checks every ``ros2 param set`` in an
  on-set callback that refuses a wrong value with its reason; a change that can
  apply at run time reaches the node's :meth:`NcsNode.on_parameter_change`.
  Its timers run on the steady clock, so that nothing waits forever on a
  ``/clock`` that never comes (``use_sim_time``).
- :func:`run_node`: STYLE.md's main() inside :func:`~ncs_ltl.ros.supervisor.run_supervised`:
  ``--help``, the command line checked before ``rclpy.init``, then init, build,
  spin until the node's ``done`` future, always shut down. A package error is one
  line (``<node>: error: ...`` on stderr, and through the node's logger, hence
  ``/rosout``) with exit status 2; Ctrl-C (or SIGTERM) exits 0. The nodes' own log
  lines go to stdout (``RCUTILS_LOGGING_USE_STDOUT=1`` unless set), so that stderr
  holds only such error lines.
- :class:`Announcer`: a node's announcements on ``ncs/run_info``.
- :func:`finish_when`: the end of a node, after a bounded wait for a condition
  (the recorder's ``closed``) and for the last messages to be acknowledged.

Exit statuses: 0 the run completed (or the node was stopped), 1 the recorder's
bag is incomplete, 2 an error of input or start-up, 3 the plant gave up after
``max_resends``, 4 the plant went silent (or never came).
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future

from ..config import Scenario, load_scenario, scenario_from_dict
from ..errors import NcsLtlError, ScenarioError
from . import messages as M
from .network import domain_in_use, free_domain_id  # noqa: F401  (re-exported: tests and benchmarks use them)
from .params import NodeParameterError, Param, check_command_line, check_value, unknown_names, usage
from .supervisor import run_supervised

__all__ = ["Announcer", "NcsNode", "NodeParameterError", "Param", "declare", "file_param", "finish_when",
           "run_node", "scenario_for", "EXIT_INCOMPLETE", "EXIT_INPUT", "EXIT_GAVE_UP", "EXIT_PLANT_LOST"]

EXIT_INCOMPLETE = 1
EXIT_INPUT = 2
EXIT_GAVE_UP = 3
EXIT_PLANT_LOST = 4

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def descriptor(p: Param) -> ParameterDescriptor:
    """The ROS descriptor of a parameter: its type, description, constraints, range and read_only flag."""
    d = ParameterDescriptor(name=p.name, type=_TYPES[type(p.default)], description=p.description,
                            additional_constraints=p.constraints(), read_only=not p.dynamic)
    if isinstance(p.default, bool) or (p.minimum is None and p.maximum is None):
        return d
    if isinstance(p.default, int):
        d.integer_range = [IntegerRange(from_value=int(p.minimum if p.minimum is not None else -(2 ** 63)),
                                        to_value=int(p.maximum if p.maximum is not None else 2 ** 63 - 1), step=0)]
    elif isinstance(p.default, float):
        d.floating_point_range = [FloatingPointRange(from_value=float(p.minimum if p.minimum is not None else -1e300),
                                                     to_value=float(p.maximum if p.maximum is not None else 1e300),
                                                     step=0.0)]
    return d


def declare(node: Node, params: Sequence[Param], kind: str) -> dict[str, Any]:
    """Declare ``params`` with typed descriptors and return their values, every override checked first.

    An override of a name the node does not have is refused (rclpy would ignore
    it); an integer given for a double parameter is taken as that double.
    """
    overrides = node._parameter_overrides  # rclpy's own table of this node's overrides (params files, -p)
    unknown_names([n for n in overrides if n not in {p.name for p in params} and not node.has_parameter(n)],
                  params, kind)
    for p in params:
        if p.name in overrides:
            raw = overrides[p.name].value
            value = check_value(p, raw)
            if isinstance(p.default, float) and not isinstance(raw, float):
                overrides[p.name] = Parameter(p.name, Parameter.Type.DOUBLE, value)
    try:
        node.declare_parameters("", [(p.name, p.default, descriptor(p)) for p in params])
    except Exception as exc:  # noqa: BLE001 - rclpy's parameter exceptions, as one line
        raise NodeParameterError(" ".join(str(exc).split())) from None
    return {p.name: check_value(p, node.get_parameter(p.name).value) for p in params}


def scenario_for(path: str, abstraction_raw: dict | None) -> Scenario:
    """The scenario from its file, or the one stored in the abstraction when ``path`` is empty."""
    if path:
        return load_scenario(path)
    if abstraction_raw is None:
        raise NodeParameterError("parameter 'scenario': give a scenario file or an abstraction file")
    try:
        return scenario_from_dict(abstraction_raw)
    except ScenarioError as exc:
        raise NodeParameterError(f"the scenario stored in the abstraction file is invalid: {exc}") from None


def file_param(value: str, name: str) -> Path:
    if not value:
        raise NodeParameterError(f"parameter {name!r}: is empty (give a file path)")
    p = Path(value).expanduser()
    if not p.is_file():
        raise NodeParameterError(f"parameter {name!r}: {p}: no such file")
    return p


class NcsNode(Node):
    """The base of the package's nodes (see the module docstring).

    Subclasses set :attr:`KIND` (the node name) and :attr:`PARAMS`, and build
    themselves in :meth:`setup`; an :class:`~ncs_ltl.errors.NcsLtlError` raised
    there is logged through the node's logger before it propagates.
    """

    KIND = "node"
    PARAMS: tuple[Param, ...] = ()

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.KIND, **kwargs)
        self.done = Future()
        self.instance = M.new_id()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._t_born = time.monotonic()
        self._specs = {p.name: p for p in self.PARAMS}
        try:
            self.params = declare(self, self.PARAMS, self.KIND)
            self.add_on_set_parameters_callback(self._on_set)
            self.add_post_set_parameters_callback(self._post_set)
            self.setup()
        except NcsLtlError as exc:
            self.get_logger().error(str(exc))
            raise

    def setup(self) -> None:  # pragma: no cover - every node overrides it
        pass

    # ------------------------------------------------------------ parameters at run time
    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        try:
            self.check_parameter_changes({prm.name: check_value(self._specs[prm.name], prm.value)
                                          for prm in parameters if prm.name in self._specs})
        except NodeParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def check_parameter_changes(self, changes: dict[str, Any]) -> None:
        """Refuse (NodeParameterError) changes set together (one ``set_parameters_atomically``); default: each alone."""
        for name, value in changes.items():
            self.check_parameter_change(name, value)

    def _post_set(self, parameters: list[Parameter]) -> None:
        for prm in parameters:
            spec = self._specs.get(prm.name)
            if spec is None or not hasattr(self, "params"):
                continue
            self.params[prm.name] = check_value(spec, prm.value)
            self.on_parameter_change(prm.name, self.params[prm.name])

    def check_parameter_change(self, name: str, value: Any) -> None:
        """Refuse (NodeParameterError) a run-time change the node cannot take; the default takes any."""

    def on_parameter_change(self, name: str, value: Any) -> None:
        """Apply a run-time change of a dynamic parameter (``self.params`` already holds the new value)."""

    # ------------------------------------------------------------ time, logging
    _silent_once = False  # the last liveness check found the plant silent (see plant_silent)

    def plant_silent(self, last_heard: float, timeout: float) -> bool:
        """Whether the plant has been silent for ``timeout`` s (monotonic ``last_heard``), on two checks in a row.

        A process that was not scheduled for a while (a loaded machine) wakes with its timer due and the
        plant's messages still queued; the next check comes after the executor has taken them, so only a
        silence that outlasts both ends the run.
        """
        silent = time.monotonic() - last_heard > timeout
        confirmed = silent and self._silent_once
        self._silent_once = silent
        return confirmed

    def steady_timer(self, period_s: float, callback: Callable[[], None]) -> Any:
        """A timer on the steady clock: it fires whether or not ``/clock`` runs."""
        return self.create_timer(period_s, callback, clock=self._steady)

    def ros_now_ns(self) -> int:
        """ROS time (sim time under ``use_sim_time``) in nanoseconds."""
        return int(self.get_clock().now().nanoseconds)

    def debug(self, message: Callable[[], str]) -> None:
        """Log ``message()`` at debug level, formatting it only when debug logging is on."""
        logger = self.get_logger()
        if logger.is_enabled_for(rclpy.logging.LoggingSeverity.DEBUG):
            logger.debug(message())

    def clock_note(self) -> str:
        """Under ``use_sim_time`` with no ``/clock`` yet: say so, once, 2 s after start; '' otherwise.

        The node never waits for the clock itself (its timers are steady): what
        ends a wait is the node's own timeout, and its message then says that no
        clock came either.
        """
        if not self.get_parameter("use_sim_time").value or self.ros_now_ns() > 0:
            return ""
        note = "use_sim_time is true and no /clock has come (the plant publishes it)"
        if not getattr(self, "_clock_noted", False) and time.monotonic() - self._t_born > 2.0:
            self._clock_noted = True
            self.get_logger().info(f"{note}: waiting for the plant")
        return note

    def error_line(self, message: str) -> None:
        """A fatal error: through the node's logger (``/rosout``) and as one line on stderr."""
        self.get_logger().error(message)
        print(f"{self.KIND}: error: {message}", file=sys.stderr, flush=True)

    def before_teardown(self) -> None:
        """Called once after the run and before DDS is torn down (the recorder closes its bag here)."""


class Announcer:
    """A node's announcements on ``ncs/run_info`` (transient local), tagged when the node has a key."""

    def __init__(self, node: NcsNode, name: str | None = None, key: bytes | None = None, depth: int | None = None,
                 stamp: Callable[[], int] | None = None) -> None:
        self.node = node
        self.name = name or node.KIND
        self.key = key
        self.stamp = stamp or node.ros_now_ns
        self._pub = node.create_publisher(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO,
                                          M.writer_qos(M.TOPIC_RUN_INFO, depth))

    @property
    def publisher(self) -> Any:
        return self._pub

    def announce(self, event: str, values: dict[str, Any], stamp_ns: int | None = None) -> None:
        values = {**values, "instance": self.node.instance}
        self._pub.publish(M.info_to_msg(self.name, event, values, self.stamp() if stamp_ns is None else stamp_ns,
                                        self.node.instance, self.key))
        self.node.debug(lambda: f"announced {event}: {sorted(values)}")


def finish_when(node: NcsNode, status: int, until: Callable[[], bool] | None = None, timeout: float = 10.0,
                on_met: Callable[[], None] | None = None, linger: float = 0.05) -> None:
    """End the node with ``status`` once ``until()`` holds (or after ``timeout`` s), ``on_met()`` called then.

    The wait runs on a steady timer, so the node keeps taking messages
    meanwhile. It replaces DDS acknowledgements, which Fast DDS only gives
    with its periodic heartbeat (1 to 3 s here), by the run's own end-to-end
    confirmations: the recorder's ``closed`` (it holds every message the run
    announced) and the others' ``bye``. ``linger`` seconds after ``on_met`` let its
    message leave the process.
    """
    start = time.monotonic()
    state: dict[str, Any] = {"met": None}

    def check() -> None:
        if node.done.done():
            state["timer"].cancel()
            return
        now = time.monotonic()
        if state["met"] is None:
            if until is not None and not until() and now - start < timeout:
                return
            state["met"] = now
            if on_met is not None:
                on_met()
        if now - state["met"] < linger:
            return
        state["timer"].cancel()
        node.done.set_result(status)

    state["timer"] = node.steady_timer(0.01, check)
    check()


def _user_args(argv: Sequence[str]) -> list[str]:
    out = []
    for tok in list(argv)[1:]:
        if tok == "--ros-args":
            break
        out.append(tok)
    return out


def run_node(make: Callable[[list[str]], NcsNode], args: Sequence[str] | None, *, kind: str, params: Sequence[Param],
             summary: str, positional: str = "", prog: str | None = None) -> int:
    """A node's main(): ``--help``, the command line checked, then the node supervised (module docstring)."""
    logging_to_stdout()
    argv = list(sys.argv if args is None else args)
    prog = prog or kind
    if any(a in ("-h", "--help") for a in _user_args(argv)):
        print(usage(f"ncs-ltl-{kind}", kind, params, summary, positional))
        return 0
    try:
        check_command_line(argv, kind, params)
    except NodeParameterError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr, flush=True)
        return EXIT_INPUT
    status = run_supervised(lambda declare_status: _run_child(make, argv, prog, declare_status), prog)
    if os.environ.get("NCS_LTL_NO_SUPERVISOR") != "1" and hasattr(os, "fork") and args is None:
        # The node ran in the child; this process only waited. Its interpreter teardown (numpy, scipy,
        # rclpy modules: about 0.3 s here) would only delay the exit status the child already earned.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    return status


def _trace(what: str) -> None:
    if os.environ.get("NCS_LTL_TRACE_EXIT"):
        print(f"[trace] {time.time():.3f} {what}", flush=True)


def logging_to_stdout() -> None:
    """Send rcutils' console lines to stdout, line-buffered, unless the user chose otherwise.

    Read once, when rcutils logging starts (``rclpy.init``, or any rcl call such
    as ``remove_ros_args``): call it first thing in a node's main().
    """
    os.environ.setdefault("RCUTILS_LOGGING_USE_STDOUT", "1")
    os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "1")


class _Interrupts:
    """Python's SIGINT handler in a node: KeyboardInterrupt while the node is made, nothing once it spins.

    rclpy's own handler (installed by ``rclpy.init``) shuts the context down, which ends the spin, and then
    calls the handler that was there before it, Python's. Python's default raises KeyboardInterrupt at
    whatever bytecode runs next; seen in the Ctrl-C test: inside rclpy's ``Task.__del__``, where it is
    printed as an ignored exception with its traceback. Once the node spins, the shutdown is rclpy's.
    """

    def __init__(self) -> None:
        self.spinning = False

    def __call__(self, signum: int, frame: Any) -> None:
        if not self.spinning:
            raise KeyboardInterrupt


def _run_child(make: Callable[[list[str]], NcsNode], argv: list[str], prog: str,
               declare_status: Callable[[int], None]) -> int:
    logging_to_stdout()
    interrupts = _Interrupts()
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not when the caller chose otherwise
        signal.signal(signal.SIGINT, interrupts)
    try:
        rclpy.init(args=argv)
    except Exception as exc:  # noqa: BLE001 - rcl's RCLError: whatever the command-line check did not catch
        first = next((ln.strip() for ln in str(exc).splitlines() if ln.strip()), type(exc).__name__)
        print(f"{prog}: error: the ROS arguments were refused: {first}", file=sys.stderr, flush=True)
        return EXIT_INPUT
    node: NcsNode | None = None
    status = EXIT_INPUT
    try:
        node = make(argv)
        interrupts.spinning = True  # from here until the process ends (teardown included)
        rclpy.spin_until_future_complete(node, node.done)
        status = int(node.done.result()) if node.done.done() else 0
    except NcsLtlError as exc:
        if node is not None:
            node.get_logger().error(str(exc))
        print(f"{prog}: error: {exc}", file=sys.stderr, flush=True)
        status = EXIT_INPUT
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except RuntimeError:
        # rclpy's SIGINT handler shuts the context down under the executor; a take that was under way then
        # fails inside rclpy ("Unable to convert call argument"). That is the interrupt, not a crash.
        if rclpy.ok():
            raise
        status = 0
    finally:
        if node is not None:
            try:
                node.before_teardown()
            except NcsLtlError as exc:
                print(f"{prog}: error: {exc}", file=sys.stderr, flush=True)
                status = status or EXIT_INPUT
        _trace("declared")
        declare_status(status)
        if node is not None:
            node.destroy_node()
        _trace("destroyed")
        rclpy.try_shutdown()
        _trace("shut down")
    return status
