# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Node parameters without ROS: their table, their checks, and the command line checked before ``rclpy.init``.

A node's parameters are a tuple of :class:`Param` (name, default, description,
range, allowed values, whether a change can apply at run time). From it come the
ROS parameter descriptors (:mod:`ncs_ltl.ros.common`), the ``--help`` text, the
defaults in ``config/<node>.yaml``, and the checks of this module.

``rclpy.init`` turns a missing ``--params-file``, a params file that is not
YAML, or ``-p name:=`` without a value into a 16-line ``RCLError``, and rclpy
silently ignores parameters a node does not declare (``-p formulaa:=phi2``).
:func:`check_command_line` therefore reads the ``--ros-args`` first, the way
rcl will, and refuses in one line (``NodeParameterError``, exit status 2):
missing or unreadable params files, files over :data:`MAX_PARAMS_FILE_BYTES`,
YAML with aliases, duplicate keys, tags or nesting deeper than
:data:`MAX_DEPTH`, a file layout that is not ``<node pattern>: ros__parameters:``,
``-p`` without ``name:=value``, and every parameter name that a section or ``-p``
gives this node but the node does not have. Types, ranges and allowed values
are checked when the node declares its parameters (the values are then rcl's
own, typed), by :func:`check_value`.
"""

from __future__ import annotations

import difflib
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

import yaml

from ..errors import NcsLtlError

#: Largest params file read (bytes); rcl itself has no limit.
MAX_PARAMS_FILE_BYTES = 1 << 20
#: Deepest YAML nesting accepted in a params file.
MAX_DEPTH = 32
#: Largest finite double a parameter may hold unless its range says less.
MAX_DOUBLE = 1e12
#: Parameters every rclpy node declares itself.
ROS_OWN = ("use_sim_time", "start_type_description_service")


class NodeParameterError(NcsLtlError, ValueError):
    """A node parameter is missing, unknown, of the wrong type or out of range (the message names it)."""


@dataclass(frozen=True)
class Param:
    """One node parameter.

    Attributes
    ----------
    name : str
    default : bool, int, float or str
        The default; its type is the parameter's type (``0`` is accepted for a float).
    description : str
        One line, shown by ``--help``, ``ros2 param describe`` and in ``config/<node>.yaml``.
    minimum, maximum : float, optional
        The allowed range (inclusive); a ROS ``integer_range``/``floating_point_range``.
    choices : tuple of str
        Allowed values of a string parameter.
    dynamic : bool
        A change at run time applies (``ros2 param set``); every other parameter is read-only.
    required : bool
        A string parameter that must not be empty.
    """

    name: str
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    dynamic: bool = False
    required: bool = False

    @property
    def type_name(self) -> str:
        return {bool: "bool", int: "integer", float: "double", str: "string"}[type(self.default)]

    def constraints(self) -> str:
        """The constraints in words (the descriptor's ``additional_constraints``)."""
        parts = []
        if self.choices:
            parts.append("one of " + ", ".join(self.choices))
        if self.minimum is not None or self.maximum is not None:
            lo = "-inf" if self.minimum is None else _num(self.minimum)
            hi = "inf" if self.maximum is None else _num(self.maximum)
            parts.append(f"in [{lo}, {hi}]")
        if self.required:
            parts.append("not empty")
        parts.append("can change at run time" if self.dynamic else "read-only once the node runs")
        return "; ".join(parts)


def _num(v: float) -> str:
    return str(int(v)) if float(v).is_integer() and abs(v) < 1e16 else f"{v:g}"


def config_text(node: str, params: Sequence[Param], sim_time: bool) -> str:
    """The text of ``config/<node>.yaml``: every parameter with its default, described (keyed ``/**``)."""
    import textwrap

    out = [f"# The {node} node: ros2 run ncs_ltl {node}"
           + (" <bag>" if node == "replay" else "") + f" --ros-args --params-file config/{node}.yaml",
           f"# (or ncs-ltl-{node} / python -m ncs_ltl.ros.{node}_node with the same arguments).",
           "# Keyed '/**' so that it applies to the node under any namespace (-r __ns:=/robot1) and any name;",
           "# give each node its own file.", "/**:", "  ros__parameters:"]
    if sim_time:
        out += ["    # follow the plant's /clock (ROS time = the run's sim time t_k = k h), as simulation nodes do",
                "    use_sim_time: true"]
    for p in params:
        out += [f"    # {line}" for line in textwrap.wrap(f"{p.description} [{p.constraints()}]", 104,
                                                          break_on_hyphens=False)]
        v = p.default
        text = (("true" if v else "false") if isinstance(v, bool) else f'"{v}"' if isinstance(v, str)
                else repr(v) if isinstance(v, float) else str(v))
        out.append(f"    {p.name}: {text}")
    return "\n".join(out) + "\n"


def check_value(p: Param, raw: Any) -> Any:
    """``raw`` as the parameter's type, or :class:`NodeParameterError` naming the parameter and the problem."""
    want = type(p.default)
    where = f"parameter {p.name!r}"
    if want is bool:
        if not isinstance(raw, bool):
            raise NodeParameterError(f"{where}: expected true or false, got {raw!r}")
        return raw
    if want is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise NodeParameterError(f"{where}: expected an integer, got {_short(raw)}")
        value: Any = raw
    elif want is float:
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise NodeParameterError(f"{where}: expected a number, got {_short(raw)}")
        value = float(raw)
        if not math.isfinite(value) or abs(value) > MAX_DOUBLE:
            raise NodeParameterError(f"{where}: expected a finite number of at most {MAX_DOUBLE:g}, got {raw!r}")
    else:
        if not isinstance(raw, str):
            raise NodeParameterError(f"{where}: expected a string, got {_short(raw)}")
        if p.required and not raw.strip():
            raise NodeParameterError(f"{where}: is empty")
        if p.choices and raw not in p.choices:
            raise NodeParameterError(f"{where}: {_short(raw)} is not one of {', '.join(p.choices)}")
        if len(raw) > 4096:
            raise NodeParameterError(f"{where}: longer than 4096 characters")
        return raw
    if p.minimum is not None and value < p.minimum:
        raise NodeParameterError(f"{where}: must be at least {_num(p.minimum)}, got {value!r}")
    if p.maximum is not None and value > p.maximum:
        raise NodeParameterError(f"{where}: must be at most {_num(p.maximum)}, got {value!r}")
    return value


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def unknown_names(names: Sequence[str], params: Sequence[Param], node: str) -> None:
    """Refuse parameter names the node does not have, suggesting the closest one."""
    known = [p.name for p in params] + list(ROS_OWN)
    for name in names:
        if name in known:
            continue
        close = difflib.get_close_matches(name, known, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise NodeParameterError(f"parameter {name!r}: the {node} has no such parameter{hint}; "
                                 f"it has {', '.join(p.name for p in params)}")


def usage(prog: str, node: str, params: Sequence[Param], summary: str, positional: str = "") -> str:
    """The ``--help`` text of a node executable."""
    lines = [f"usage: {prog} {positional}[--ros-args [-p NAME:=VALUE ...] [--params-file FILE] "
             f"[-r __ns:=/NAMESPACE] ...]", "", summary, "", "parameters (-p NAME:=VALUE, or a params file "
             f"keyed '/**:' then 'ros__parameters:', like config/{node}.yaml):"]
    for p in params:
        default = repr(p.default) if isinstance(p.default, str) else str(p.default).lower() \
            if isinstance(p.default, bool) else str(p.default)
        lines.append(f"  {p.name} ({p.type_name}, default {default}): {p.description}")
        lines.append(f"      {p.constraints()}")
    lines.append("  use_sim_time (bool): follow /clock (the plant publishes it), as ROS simulators do")
    return "\n".join(lines)


# ---------------------------------------------------------------- YAML that refuses
class _StrictLoader(yaml.SafeLoader):
    """safe_load without aliases (no YAML bombs), duplicate keys, explicit tags or deep nesting."""

    def compose_node(self, parent: Any, index: Any) -> Any:  # noqa: D401 - PyYAML hook
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.YAMLError(f"line {event.start_mark.line + 1}: aliases (*name) are not accepted")
        self._depth = getattr(self, "_depth", 0) + 1
        try:
            if self._depth > MAX_DEPTH:
                raise yaml.YAMLError(f"nested deeper than {MAX_DEPTH} levels")
            event = self.peek_event()
            implicit = getattr(event, "implicit", True)
            explicit = not any(implicit) if isinstance(implicit, tuple) else not implicit
            if getattr(event, "tag", None) is not None and explicit:
                raise yaml.YAMLError(f"line {event.start_mark.line + 1}: explicit tags ({event.tag}) are not accepted")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:
                raise yaml.YAMLError(f"line {key_node.start_mark.line + 1}: a key must be a scalar") from None
            if duplicate:
                raise yaml.YAMLError(f"line {key_node.start_mark.line + 1}: duplicate key {key!r}")
            seen.add(key)
        return super().construct_mapping(node, deep)


def load_yaml_text(text: str, where: str) -> Any:
    """Parse YAML text with the strict loader; :class:`NodeParameterError` (one line) when it is refused."""
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        detail = " ".join(str(exc).split())
        raise NodeParameterError(f"{where}: not valid YAML ({detail[:200]})") from None
    except RecursionError:
        raise NodeParameterError(f"{where}: nested too deeply") from None


def read_params_file(path: str) -> dict[str, Any]:
    """A params file, read and parsed under the limits of the module docstring."""
    where = f"--params-file {path}"
    p = Path(path)
    try:
        if not p.is_file():
            raise NodeParameterError(f"{where}: no such file")
        size = p.stat().st_size
        if size > MAX_PARAMS_FILE_BYTES:
            raise NodeParameterError(f"{where}: {size} bytes, more than the {MAX_PARAMS_FILE_BYTES} accepted")
        data = p.read_bytes()
    except OSError as exc:
        raise NodeParameterError(f"{where}: cannot read it ({exc.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise NodeParameterError(f"{where}: not UTF-8 text") from None
    doc = load_yaml_text(text, where)
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise NodeParameterError(f"{where}: expected '<node>: ros__parameters: ...' at the top level")
    for key, section in doc.items():
        if not isinstance(key, str) or not isinstance(section, dict) or "ros__parameters" not in section:
            raise NodeParameterError(f"{where}: section {key!r} has no 'ros__parameters:' mapping")
        if set(section) != {"ros__parameters"} or not isinstance(section["ros__parameters"], dict):
            raise NodeParameterError(f"{where}: section {key!r} must hold only a 'ros__parameters:' mapping")
    return doc


def flatten(params: dict[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """``name -> value`` pairs, nested mappings joined with dots (as rcl reads them)."""
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from flatten(value, name + ".")
        else:
            yield name, value


def pattern_matches(pattern: str, fqn: str) -> bool:
    """Whether a params-file key (``/**``, ``plant``, ``/robot1/*``, ...) applies to the node ``fqn``.

    As rclpy matches them: a key without a leading slash is absolute (``plant`` is
    ``/plant``), ``*`` is one name token and ``**`` any number of them.
    """
    pat = [t for t in ("/" + pattern.lstrip("/")).split("/") if t]
    name = [t for t in fqn.split("/") if t]

    def match(i: int, j: int) -> bool:
        if i == len(pat):
            return j == len(name)
        if pat[i] == "**":
            return any(match(i + 1, jj) for jj in range(j, len(name) + 1))
        return j < len(name) and (pat[i] == "*" or pat[i] == name[j]) and match(i + 1, j + 1)

    return match(0, 0)


@dataclass(frozen=True)
class RosArgs:
    """What the ``--ros-args`` of a command line say about a node (see :func:`parse_ros_args`)."""

    params_files: tuple[str, ...]
    overrides: tuple[tuple[str, str], ...]   # (name, value text) of each -p
    namespace: str
    node_name: str | None


_VALUED = {"-p", "--param", "--params-file", "-r", "--remap", "-e", "--enclave", "--log-level",
           "--log-config-file", "--log-file-name"}


def parse_ros_args(argv: Sequence[str], default_name: str) -> RosArgs:
    """The params files, ``-p`` overrides, namespace and node name of the ``--ros-args`` sections of ``argv``."""
    files: list[str] = []
    overrides: list[tuple[str, str]] = []
    namespace = "/"
    node_name: str | None = None
    in_ros = False
    args = list(argv)
    i = 0
    while i < len(args):
        tok = args[i]
        if tok == "--ros-args":
            in_ros = True
        elif tok == "--" and in_ros:
            in_ros = False
        elif in_ros and tok in _VALUED:
            if i + 1 >= len(args) or args[i + 1] in ("--ros-args", "--"):
                raise NodeParameterError(f"{tok}: expects a value after it")
            value = args[i + 1]
            i += 1
            if tok == "--params-file":
                files.append(value)
            elif tok in ("-p", "--param"):
                name, sep, text = value.partition(":=")
                if not sep or not name:
                    raise NodeParameterError(f"{tok} {value}: expected NAME:=VALUE")
                if not text:
                    raise NodeParameterError(f"parameter {name!r}: '{tok} {value}' gives no value "
                                             f"(an empty string is written {name}:=\"''\")")
                overrides.append((name, text))
            elif tok in ("-r", "--remap"):
                lhs, sep, rhs = value.partition(":=")
                target = lhs.rsplit(":", 1)[-1] if lhs.count(":") == 1 else lhs
                node_prefix = lhs.split(":", 1)[0] if lhs.count(":") == 1 else None
                if node_prefix and node_prefix != (node_name or default_name):
                    pass  # a rule for another node of the process
                elif target == "__ns" and sep:
                    namespace = rhs if rhs.startswith("/") else "/" + rhs
                elif target in ("__node", "__name") and sep:
                    node_name = rhs
        i += 1
    return RosArgs(tuple(files), tuple(overrides), namespace, node_name)


def check_command_line(argv: Sequence[str], node: str, params: Sequence[Param]) -> RosArgs:
    """Refuse, in one line, what ``rclpy.init`` would turn into a traceback or silently ignore (module docstring)."""
    ros = parse_ros_args(argv, node)
    name = ros.node_name or node
    fqn = (ros.namespace.rstrip("/") + "/" + name) if ros.namespace != "/" else "/" + name
    for path in ros.params_files:
        doc = read_params_file(path)
        for key, section in doc.items():
            if pattern_matches(key, fqn):
                names = [n for n, _ in flatten(section["ros__parameters"])]
                try:
                    unknown_names(names, params, node)
                except NodeParameterError as exc:
                    raise NodeParameterError(f"--params-file {path}: {exc}") from None
    given: dict[str, str] = {}
    for pname, text in ros.overrides:
        unknown_names([pname], params, node)
        load_yaml_text(text, f"parameter {pname!r}")
        if given.get(pname, text) != text:  # rcl would keep the first when the types differ, the last otherwise
            raise NodeParameterError(f"parameter {pname!r}: given twice with -p ({given[pname]!r}, then {text!r})")
        given[pname] = text
    return ros


def env_flag(name: str) -> bool:
    return os.environ.get(name, "").strip().lower() in ("1", "true", "yes", "on")
