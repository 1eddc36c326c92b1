"""What every node shares: typed parameters with one-line errors, the main() pattern, announcements."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.task import Future

from ..config import Scenario, load_scenario, scenario_from_dict
from ..errors import NcsLtlError, ScenarioError
from . import messages as M
from .network import domain_in_use, free_domain_id  # noqa: F401  (re-exported: tests and benchmarks use them)


class NodeParameterError(NcsLtlError, ValueError):
    """A node parameter is missing, of the wrong type or out of range (the message names it)."""


@dataclass(frozen=True)
class Param:
    """A node parameter: name, default (its type is the parameter's type), one-line description."""

    name: str
    default: Any
    description: str
    minimum: float | None = None


def declare(node: Node, params: Sequence[Param]) -> dict[str, Any]:
    """Declare parameters and return their values, checked against the defaults' types.

    Parameters are declared with dynamic typing so that a wrong type in a
    parameter file becomes our one-line error (and ``0`` is accepted for a
    float), not rclpy's exception.
    """
    values: dict[str, Any] = {}
    for p in params:
        desc = ParameterDescriptor(description=p.description, dynamic_typing=True)
        raw = node.declare_parameter(p.name, p.default, desc).value
        values[p.name] = _coerce(p, raw)
    return values


def _coerce(p: Param, raw: Any) -> Any:
    want = type(p.default)
    where = f"parameter {p.name!r}"
    if want is bool:
        if not isinstance(raw, bool):
            raise NodeParameterError(f"{where}: expected true or false, got {raw!r}")
        return raw
    if want is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise NodeParameterError(f"{where}: expected an integer, got {raw!r}")
        value: Any = raw
    elif want is float:
        if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not math.isfinite(raw):
            raise NodeParameterError(f"{where}: expected a finite number, got {raw!r}")
        value = float(raw)
    elif want is str:
        if not isinstance(raw, str):
            raise NodeParameterError(f"{where}: expected a string, got {raw!r}")
        value = raw
    else:  # pragma: no cover - only the four types above are used
        value = raw
    if p.minimum is not None and value < p.minimum:
        raise NodeParameterError(f"{where}: must be at least {p.minimum:g}, got {value!r}")
    return value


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


class Announcer:
    """Publishes a node's announcements on ``/ncs/run_info`` (transient local)."""

    def __init__(self, node: Node, name: str, period_ns: int = 1):
        self.name = name
        self.period_ns = period_ns
        self.seq = 0
        self._pub = node.create_publisher(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO,
                                          M.qos_profile(M.TOPIC_RUN_INFO))

    @property
    def publisher(self) -> Any:
        return self._pub

    def announce(self, event: str, values: dict[str, Any], k: int = 0) -> None:
        self._pub.publish(M.info_to_msg(self.name, event, self.seq, values, k, self.period_ns))
        self.seq += 1


def run_node(prog: str, make: Callable[[Sequence[str] | None], Any], args: Sequence[str] | None = None) -> int:
    """STYLE.md's main(): init, build, spin until the node's ``done`` future, always shut down.

    ``make(args)`` builds the node; a package error while building or running
    is printed as one line (``<prog>: error: ...``) with exit status 2. The
    node's ``done`` future carries the exit status (0 = the run completed).
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make(args)
        rclpy.spin_until_future_complete(node, node.done)
        return int(node.done.result()) if node.done.done() else 130
    except NcsLtlError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    except RuntimeError:
        # rclpy's SIGINT handler shuts the context down under the executor; a take that was under way then
        # fails inside rclpy ("Unable to convert call argument"). That is the interrupt, not a crash.
        if not rclpy.ok():
            return 130
        raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def finish(node: Node, future: Future, status: int, publishers: Sequence[Any] = (), ack_timeout: float = 1.0) -> None:
    """Wait (bounded) until reliable subscribers have acknowledged ``publishers``' messages, then resolve ``done``.

    Only the publishers whose last messages were just sent need this (the
    final ground truth, the ``done`` announcement): a subscriber that has
    already left never acknowledges, so each wait is bounded by ``ack_timeout``.
    """
    from rclpy.duration import Duration

    for pub in publishers:
        try:
            pub.wait_for_all_acked(Duration(seconds=ack_timeout))
        except Exception:  # pragma: no cover - a publisher already destroyed at shutdown
            pass
    if not future.done():
        future.set_result(status)
