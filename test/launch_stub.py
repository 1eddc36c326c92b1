# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""A stub of the ``launch``/``launch_ros`` API: enough to load ``launch/ncs_ltl.launch.py`` and run what it says.

``launch`` does not install from the package index, so the launch file is tested
by loading it against these stand-ins, which record what it asks for, and by
turning each ``Node`` into the command line ``launch_ros`` would run
(``<executable> --ros-args -r __node:=<name> -r __ns:=/<namespace> --params-file
<file> -p <name>:=<value> -r <from>:=<to>``), resolving the substitutions the way
``launch`` does. Nothing here is a mock of the package: the commands run the
real nodes.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import sys
import types
from pathlib import Path
from typing import Any, Iterator


class Substitution:
    def perform(self, context: dict[str, Any]) -> str:  # pragma: no cover - every stand-in overrides it
        raise NotImplementedError


class LaunchConfiguration(Substitution):
    def __init__(self, name: str):
        self.name = name

    def perform(self, context: dict[str, Any]) -> str:
        return str(context["arguments"][self.name])


class PathJoinSubstitution(Substitution):
    def __init__(self, parts: list[Any]):
        self.parts = list(parts)

    def perform(self, context: dict[str, Any]) -> str:
        return os.path.join(*[perform(p, context) for p in self.parts])


class FindPackageShare(Substitution):
    def __init__(self, package: str):
        self.package = package

    def perform(self, context: dict[str, Any]) -> str:
        return str(context["share"][self.package])


class ParameterValue:
    def __init__(self, value: Any, value_type: type | None = None):
        self.value, self.value_type = value, value_type

    def evaluate(self, context: dict[str, Any]) -> Any:
        text = perform(self.value, context)
        return self.value_type(text) if self.value_type is not None else text


def perform(value: Any, context: dict[str, Any]) -> str:
    return value.perform(context) if isinstance(value, Substitution) else str(value)


class _Recorded:
    def __init__(self, *args: Any, **kwargs: Any):
        self.args, self.kwargs = args, kwargs


class Node(_Recorded):
    pass


class DeclareLaunchArgument(_Recorded):
    @property
    def name(self) -> str:
        return self.args[0]


class RegisterEventHandler(_Recorded):
    pass


class OnProcessExit(_Recorded):
    pass


class EmitEvent(_Recorded):
    pass


class Shutdown(_Recorded):
    pass


class LaunchDescription:
    def __init__(self, entities: list[Any]):
        self.entities = list(entities)

    def of(self, kind: type) -> list[Any]:
        return [e for e in self.entities if isinstance(e, kind)]


_MODULES = {
    "launch": {"LaunchDescription": LaunchDescription},
    "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument, "EmitEvent": EmitEvent,
                       "RegisterEventHandler": RegisterEventHandler},
    "launch.event_handlers": {"OnProcessExit": OnProcessExit},
    "launch.events": {"Shutdown": Shutdown},
    "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration, "PathJoinSubstitution": PathJoinSubstitution},
    "launch_ros": {},
    "launch_ros.actions": {"Node": Node},
    "launch_ros.parameter_descriptions": {"ParameterValue": ParameterValue},
    "launch_ros.substitutions": {"FindPackageShare": FindPackageShare},
}


@contextlib.contextmanager
def installed() -> Iterator[None]:
    """The stand-in modules in ``sys.modules`` for the ``with`` block (a real launch, if importable, is set aside)."""
    saved = {name: sys.modules.get(name) for name in _MODULES}
    try:
        for name, attrs in _MODULES.items():
            mod = types.ModuleType(name)
            mod.__dict__.update(attrs)
            sys.modules[name] = mod
        yield
    finally:
        for name, mod in saved.items():
            if mod is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = mod


def load(path: Path) -> LaunchDescription:
    """``generate_launch_description()`` of a launch file, built against the stand-ins."""
    with installed():
        spec = importlib.util.spec_from_file_location("launch_file_under_test", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.generate_launch_description()


def node_commands(desc: LaunchDescription, arguments: dict[str, str], share: dict[str, Path]) -> list[dict]:
    """What ``launch_ros`` would run for each ``Node``: its name, executable and ``--ros-args``."""
    values = {a.name: a.kwargs.get("default_value", "") for a in desc.of(DeclareLaunchArgument)}
    unknown = set(arguments) - set(values)
    assert not unknown, f"launch arguments not declared: {sorted(unknown)}"
    context = {"arguments": {**values, **arguments}, "share": share}
    out = []
    for node in desc.of(Node):
        kw = node.kwargs
        ros = ["--ros-args", "-r", f"__node:={kw['name']}"]
        ns = perform(kw.get("namespace", ""), context).strip("/")
        if ns:
            ros += ["-r", f"__ns:=/{ns}"]
        for entry in kw.get("parameters", []):
            if isinstance(entry, dict):
                for key, value in entry.items():
                    v = value.evaluate(context) if isinstance(value, ParameterValue) else perform(value, context)
                    ros += ["-p", f"{key}:={json.dumps(v)}"]
            else:
                ros += ["--params-file", perform(entry, context)]
        for a, b in kw.get("remappings", []):
            ros += ["-r", f"{perform(a, context)}:={perform(b, context)}"]
        out.append({"package": kw["package"], "executable": kw["executable"], "name": kw["name"], "ros_args": ros,
                    "namespace": ns})
    return out
