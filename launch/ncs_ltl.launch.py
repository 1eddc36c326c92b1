# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""One complete networked system: recorder, controller and plant, under a namespace of its own.

    ros2 launch ncs_ltl ncs_ltl.launch.py abstraction:=out/abstraction.json formula:=phi1 steps:=800
    ros2 launch ncs_ltl ncs_ltl.launch.py namespace:=robot1 bag:=out/robot1_bag ...

Each node reads its parameter file from the package's share folder
(``config/<node>.yaml``, keyed ``/**`` so that it applies under any namespace),
then the launch arguments. The topics are relative (``<namespace>/ncs/...``),
and ``/clock`` is remapped to the namespace's own ``clock``, which that
namespace's plant publishes: systems launched side by side on one domain do not
share topics or a clock. The launch ends when the recorder has closed its bag
(it does so when the plant announces the end of the run, or goes silent).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = "ncs_ltl"

ARGUMENTS = (
    ("namespace", "", "namespace of the whole system ('' = the root): its topics are <namespace>/ncs/..."),
    ("abstraction", "out/abstraction.json", "abstraction file (ncs-ltl abstract)"),
    ("formula", "phi1", "LTL formula (Spot syntax) or phi1/phi2/phi3; the plant pairs only with a controller "
                        "serving it"),
    ("steps", "800", "number of steps k = 0 .. steps"),
    ("bag", "out/bag", "bag folder the recorder writes"),
    ("time_scale", "0.0", "0 = lockstep; 1 = real time"),
    ("seed", "0", "seed of the disturbance"),
    ("key_file", "", "shared key file: authenticate every message (HMAC-SHA256); '' = none"),
)


def _config(node: str) -> PathJoinSubstitution:
    return PathJoinSubstitution([FindPackageShare(PACKAGE), "config", f"{node}.yaml"])


def generate_launch_description() -> LaunchDescription:
    arg = {name: LaunchConfiguration(name) for name, _, _ in ARGUMENTS}
    common = {"namespace": arg["namespace"], "output": "screen", "remappings": [("/clock", "clock")],
              "package": PACKAGE}
    text = {name: ParameterValue(arg[name], value_type=str) for name in ("abstraction", "formula", "bag", "key_file")}
    recorder = Node(executable="recorder", name="recorder", parameters=[
        _config("recorder"), {"bag": text["bag"], "key_file": text["key_file"]}], **common)
    controller = Node(executable="controller", name="controller", parameters=[
        _config("controller"), {"abstraction": text["abstraction"], "formula": text["formula"],
                                "key_file": text["key_file"]}], **common)
    plant = Node(executable="plant", name="plant", parameters=[
        _config("plant"), {"abstraction": text["abstraction"], "formula": text["formula"],
                           "steps": ParameterValue(arg["steps"], value_type=int),
                           "seed": ParameterValue(arg["seed"], value_type=int),
                           "time_scale": ParameterValue(arg["time_scale"], value_type=float),
                           "key_file": text["key_file"]}], **common)
    return LaunchDescription([
        *[DeclareLaunchArgument(name, default_value=default, description=text) for name, default, text in ARGUMENTS],
        recorder, controller, plant,
        RegisterEventHandler(OnProcessExit(target_action=recorder, on_exit=[EmitEvent(event=Shutdown())])),
    ])
