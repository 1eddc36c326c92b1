# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The networked system on ROS 2: the only part of ncs_ltl that imports rclpy or ``*_msgs``.

- :mod:`~ncs_ltl.ros.messages`: topics, QoS, message conversions and validation (the wire format);
- :mod:`~ncs_ltl.ros.plant_node`, :mod:`~ncs_ltl.ros.controller_node`: the two ends of Algorithm 1;
- :mod:`~ncs_ltl.ros.recorder_node`, :mod:`~ncs_ltl.ros.replay_node`: the traffic log and its playback;
- :mod:`~ncs_ltl.ros.bag`: rosbag2-layout MCAP bags (crash-safe writer), written and read without rclpy;
- :mod:`~ncs_ltl.ros.common`: the node base (typed parameters, run-time checks), the main() pattern,
  announcements, the bounded end;
- :mod:`~ncs_ltl.ros.params`: the parameter tables' checks and the command line checked before
  ``rclpy.init``, without ROS;
- :mod:`~ncs_ltl.ros.supervisor`: the node process that always exits (the Fast DDS teardown hang), without ROS;
- :mod:`~ncs_ltl.ros.network`: a launch-free launcher of node processes.

Importing this package imports nothing of ROS: :mod:`~ncs_ltl.ros.bag`,
:mod:`~ncs_ltl.ros.messages`, :mod:`~ncs_ltl.ros.params` and
:mod:`~ncs_ltl.ros.supervisor` work where ROS is not installed.
"""
