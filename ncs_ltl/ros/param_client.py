# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Set a node's parameters from another process, as ``ros2 param set`` does (that CLI is not installed here).

:class:`ParameterClient` holds a private :class:`rclpy.context.Context` with
one node, spun on a thread of its own, and calls the target node's
``set_parameters`` service (``rclpy.parameter_client.AsyncParameterClient``,
the client ``ros2 param`` uses). It also follows the run's step from
``ncs/ground_truth`` under the same namespace, so that a caller can set a
parameter "at step 500" of a run (:meth:`ParameterClient.wait_for_step`).

From a shell::

    python -m ncs_ltl.ros.param_client /controller formula "F p3 & F G p4"
    python -m ncs_ltl.ros.param_client /robot1/controller formula phi2

prints ``set`` and exits 0, or prints ``ncs-ltl-param: error: <reason>`` (the
node's refusal) and exits 1; a client error (no such node within the timeout)
exits 2.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass
from typing import Any, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_parameters

from ..errors import NcsLtlError
from . import messages as M
from .network import NetworkError


@dataclass(frozen=True)
class SetResult:
    """The answer of one ``set_parameters`` call.

    Attributes
    ----------
    successful : bool
    reason : str
        The node's reason for a refusal ('' when set).
    round_trip_s : float
        Wall time from the call to the answer (the service round trip, the node's decision included).
    step : int
        The last step of the run seen on ``ncs/ground_truth`` when the call was made (-1: none yet).
    """

    successful: bool
    reason: str
    round_trip_s: float
    step: int


class ParameterClient:
    """A private ROS context whose node sets ``target``'s parameters (see the module docstring).

    Parameters
    ----------
    target : str
        The node's fully qualified name, e.g. ``/controller`` or ``/robot1/controller``.
    domain_id : int, optional
        ROS domain (default: ``ROS_DOMAIN_ID``).
    period_ns : int
        The run's step period (for the step of a ground-truth stamp); 0 = do not follow the run.
    """

    def __init__(self, target: str, domain_id: int | None = None, period_ns: int = 0) -> None:
        if not target.startswith("/"):
            target = "/" + target
        self.target = target
        namespace = target.rsplit("/", 1)[0] or "/"
        self.context = Context()
        kwargs = {} if domain_id is None else {"domain_id": int(domain_id)}
        rclpy.init(context=self.context, **kwargs)
        try:
            self.node = rclpy.create_node(f"ncs_ltl_param_client_{M.new_id()}", namespace=namespace,
                                          context=self.context)
            # The depth of the node's own parameter services (1000), not the services' default of 10: a client
            # slowed by a loaded machine during a flood would otherwise lose responses from its reader's queue.
            self.client = AsyncParameterClient(self.node, target, qos_profile=qos_profile_parameters)
            self.step = -1
            self.period_ns = int(period_ns)
            if self.period_ns > 0:
                self.node.create_subscription(M.message_class(M.TYPE_STATE), M.TOPIC_GROUND_TRUTH, self._on_truth,
                                              M.qos_profile(M.TOPIC_GROUND_TRUTH))
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except Exception:
            rclpy.try_shutdown(context=self.context)
            raise
        self._thread = threading.Thread(target=self._spin, name="param-client", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, RuntimeError):  # the context shut down under the executor
            pass

    def _on_truth(self, msg: Any) -> None:
        sec, nsec = msg.header.stamp.sec, msg.header.stamp.nanosec
        self.step = max(self.step, int((sec * 1_000_000_000 + nsec) // self.period_ns))

    def wait_ready(self, timeout: float = 60.0) -> None:
        """Wait until the target's parameter services are there; :class:`NetworkError` after ``timeout`` s."""
        end = time.monotonic() + timeout
        while not self.client.services_are_ready():
            if time.monotonic() > end:
                raise NetworkError(f"{self.target}: no parameter services within {timeout:g} s (is the node "
                                   f"running on this ROS_DOMAIN_ID?)")
            time.sleep(0.01)

    def wait_for_step(self, k: int, timeout: float = 120.0) -> int:
        """Wait until the run's ground truth reaches step ``k``; the step seen."""
        end = time.monotonic() + timeout
        while self.step < k:
            if time.monotonic() > end:
                raise NetworkError(f"the run did not reach step {k} within {timeout:g} s (last seen {self.step})")
            time.sleep(0.0005)
        return self.step

    def set(self, name: str, value: Any, timeout: float = 30.0) -> SetResult:
        """Set one parameter and wait for the node's answer."""
        step = self.step
        t0 = time.perf_counter()
        future = self.client.set_parameters([Parameter(name, value=value)])
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout):
            raise NetworkError(f"{self.target}: no answer to setting {name!r} within {timeout:g} s")
        dt = time.perf_counter() - t0
        result = future.result().results[0]
        return SetResult(bool(result.successful), str(result.reason), dt, step)

    def set_async(self, name: str, value: Any) -> Any:
        """Send one set request and return its future at once (a flood does not wait for answers)."""
        return self.client.set_parameters([Parameter(name, value=value)])

    def close(self) -> None:
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5)
        try:
            self.node.destroy_node()
        except Exception:  # noqa: BLE001 - the context is gone already
            pass

    def __enter__(self) -> "ParameterClient":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def run_with_requests(graph: Any, abstraction: Any, bag: Any, steps: int, period_ns: int,
                      requests: Sequence[tuple[int, Any]] = (), *, formula: str = "phi1", seed: int = 0,
                      name: str = "", flood: Sequence[Any] = (), flood_rate: float = 100.0,
                      timeout: float = 300.0) -> tuple[list[SetResult], list[bool | None]]:
    """A lockstep run of recorder, controller and plant whose controller's ``formula`` is set while it runs.

    Each ``(k, value)`` of ``requests`` is set (and answered) once the run's
    ground truth reaches step ``k``. ``flood`` values, if given, are sent
    cyclically at ``flood_rate`` per second without waiting for the answers,
    from step 0 until the plant's last step (after the ``requests``).

    The plant starts paced (one step per second, waiting for every packet) and
    is set to lockstep (``time_scale`` 0) once the client hears its first ground
    truth: a lockstep run can be over before the client's subscription is
    matched on a loaded machine. With ``late_packet: wait`` the pacing changes
    no state. The processes are ``<name>recorder``, ``<name>controller`` and
    ``<name>plant``; ``period_ns`` is the scenario's step
    (``messages.step_period_ns``); the caller checks their exit codes (``graph.wait``).

    Returns
    -------
    answers : list of SetResult
        One per request, in order.
    flooded : list of bool or None
        The flood's answers (accepted or refused), in the order sent; None for
        the last ones if the controller exited (the run over) before answering.
    """
    graph.start(f"{name}recorder", "recorder", bag=bag, use_sim_time=True)
    graph.start(f"{name}controller", "controller", abstraction=abstraction, formula=formula, use_sim_time=True)
    end = time.monotonic() + timeout

    def answered(ask: Any, what: str) -> Any:
        """The answer to ``ask()``, asked again every 2 s until one comes (idempotent requests only)."""
        while True:
            future = ask()
            t_ask = time.monotonic()
            while not future.done() and time.monotonic() - t_ask < 2.0:
                time.sleep(0.005)
            if future.done():
                return future.result()
            if time.monotonic() > end:
                raise NetworkError(f"no answer to {what} within {timeout:g} s")

    answers: list[SetResult] = []
    futures: list[Any] = []
    with ParameterClient("/controller", graph.domain_id, period_ns=period_ns) as client:
        client.wait_ready()
        # The reply path matched before the run: a request sent just after the service shows up can be lost
        # (the server has not yet matched the client's reply reader), so ask again until one is answered.
        answered(lambda: client.client.get_parameters(["formula"]), "getting formula")
        graph.start(f"{name}plant", "plant", abstraction=abstraction, steps=steps, seed=seed, disturbance="uniform",
                    time_scale=20.0, late_packet="wait", formula=formula, packet_timeout=20.0)
        plant = AsyncParameterClient(client.node, f"{client.target.rsplit('/', 1)[0]}/plant",
                                     qos_profile=qos_profile_parameters)
        client.wait_for_step(0, timeout)
        res = answered(lambda: plant.set_parameters([Parameter("time_scale", value=0.0)]),
                       "setting the plant's time_scale")
        if not res.results[0].successful:
            raise NetworkError(f"the plant refused time_scale 0: {res.results[0].reason}")
        for k, value in requests:
            client.wait_for_step(k, timeout)
            answers.append(client.set("formula", value))
        i = 0
        while flood and graph.running(f"{name}plant") and client.step < steps - 50 and time.monotonic() < end:
            futures.append(client.set_async("formula", flood[i % len(flood)]))
            i += 1
            time.sleep(1.0 / flood_rate)
        flooded: list[bool | None] = []
        gone = None  # when the controller was first seen to have exited
        for f in futures:  # an answer lost to the controller's exit at the run's end is None
            while not f.done() and time.monotonic() < end:
                if not graph.running(f"{name}controller"):
                    gone = gone or time.monotonic()
                    if time.monotonic() - gone > 2.0:  # the last replies had time to arrive
                        break
                time.sleep(0.002)
            flooded.append(bool(f.result().results[0].successful) if f.done() else None)
    return answers, flooded


def _value(text: str) -> Any:
    """A parameter value from the command line, as ``ros2 param set`` reads it (YAML)."""
    from .params import load_yaml_text

    return load_yaml_text(text, "value")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m ncs_ltl.ros.param_client NODE NAME VALUE``."""
    args = list(sys.argv[1:] if argv is None else argv)
    prog = "ncs-ltl-param"
    if len(args) != 3 or any(a in ("-h", "--help") for a in args):
        print(f"usage: {prog} NODE NAME VALUE   (e.g. /controller formula 'F p3 & F G p4')")
        return 0 if any(a in ("-h", "--help") for a in args) else 2
    node, name, text = args
    try:
        value = _value(text)
        with ParameterClient(node) as client:
            client.wait_ready(10.0)
            res = client.set(name, value)
    except NcsLtlError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    if not res.successful:
        print(f"{prog}: error: {res.reason}", file=sys.stderr)
        return 1
    print("set")
    return 0


if __name__ == "__main__":
    sys.exit(main())
