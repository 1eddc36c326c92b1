# The replay node: ros2 run ncs_ltl replay <bag> --ros-args --params-file config/replay.yaml
# (or ncs-ltl-replay / python -m ncs_ltl.ros.replay_node with the same arguments).
# Keyed '/**' so that it applies to the node under any namespace (-r __ns:=/robot1) and any name;
# give each node its own file.
/**:
  ros__parameters:
    # bag folder (or .mcap file) to replay [read-only once the node runs]
    bag: ""
    # playback rate factor (2 = twice as fast) [in [0.001, 1000000]; can change at run time]
    rate: 1.0
    # publish clock (/clock) from the bag's log times [read-only once the node runs]
    clock: true
    # subscribers every topic must have before the first message [in [0, 1000]; read-only once the node runs]
    wait_for_subscribers: 0
    # seconds to wait for those subscribers [in [0.1, 86400]; read-only once the node runs]
    match_timeout: 60.0
    # comma-separated topics to replay ('' = all) [read-only once the node runs]
    topics: ""
