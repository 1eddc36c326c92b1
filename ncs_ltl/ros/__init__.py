"""The networked system on ROS 2: the only part of ncs_ltl that imports rclpy or ``*_msgs``.

- :mod:`~ncs_ltl.ros.messages`: topics, QoS, message conversions and validation (the wire format);
- :mod:`~ncs_ltl.ros.plant_node`, :mod:`~ncs_ltl.ros.controller_node`: the two ends of Algorithm 1;
- :mod:`~ncs_ltl.ros.recorder_node`, :mod:`~ncs_ltl.ros.replay_node`: the traffic log and its playback;
- :mod:`~ncs_ltl.ros.bag`: rosbag2-layout MCAP bags, written and read without rclpy;
- :mod:`~ncs_ltl.ros.common`: node parameters, the main() pattern, announcements.

Importing this package imports nothing of ROS: :mod:`~ncs_ltl.ros.bag` and
:mod:`~ncs_ltl.ros.messages` work where ROS is not installed.
"""
