# The recorder node: ros2 run ncs_ltl recorder --ros-args --params-file config/recorder.yaml
recorder:
  ros__parameters:
    # bag folder to write (rosbag2 layout: metadata.yaml + one .mcap)
    bag: "out/bag"
    # replace an existing bag folder
    overwrite: false
    # abstraction file to store in the bag ('' = the one the controller announces)
    abstraction: ""
    # stop when the plant announces the end of the run
    stop_on_done: true
    # seconds to wait, after the plant's 'done', for the last messages
    done_timeout: 10.0
    # seconds between chunk flushes (what a crash can lose at most)
    flush_period: 0.5
    # bytes per MCAP chunk
    chunk_size: 262144
