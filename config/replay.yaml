# The replay node: ros2 run ncs_ltl replay <bag> --ros-args --params-file config/replay.yaml
replay:
  ros__parameters:
    # bag folder (or .mcap file) to replay
    bag: ""
    # playback rate factor (2 = twice as fast)
    rate: 1.0
    # subscribers every topic must have before the first message
    wait_for_subscribers: 0
    # seconds to wait for those subscribers
    match_timeout: 60.0
    # comma-separated topics to replay ('' = all)
    topics: ""
