# The recorder node: ros2 run ncs_ltl recorder --ros-args --params-file config/recorder.yaml
# (or ncs-ltl-recorder / python -m ncs_ltl.ros.recorder_node with the same arguments).
# Keyed '/**' so that it applies to the node under any namespace (-r __ns:=/robot1) and any name;
# give each node its own file.
/**:
  ros__parameters:
    # follow the plant's /clock (ROS time = the run's sim time t_k = k h), as simulation nodes do
    use_sim_time: true
    # bag folder to write (rosbag2 layout: metadata.yaml + one .mcap) [not empty; read-only once the node
    # runs]
    bag: "out/bag"
    # replace an existing bag folder [read-only once the node runs]
    overwrite: false
    # abstraction file to store in the bag ('' = the one the run's controller announces) [read-only once the
    # node runs]
    abstraction: ""
    # stop when the plant announces the end of the run [can change at run time]
    stop_on_done: true
    # seconds to wait, after the plant's 'done', for the last messages [in [0, 3600]; can change at run time]
    done_timeout: 10.0
    # seconds between commits of the bag (what a kill -9 can lose at most) [in [0.01, 60]; can change at run
    # time]
    flush_period: 0.1
    # bytes per MCAP chunk [in [1024, 67108864]; read-only once the node runs]
    chunk_size: 262144
    # record this plant run ('' = the first plant that announces itself) [read-only once the node runs]
    run_id: ""
    # shared key file: check the HMAC tags of the run (foreign without a valid one) [read-only once the node
    # runs]
    key_file: ""
    # seconds without any message of the run's plant before the bag is closed [in [0.1, 3600]; can change at
    # run time]
    plant_timeout: 5.0
    # seconds to wait for a plant to announce itself before giving up [in [0.1, 86400]; can change at run
    # time]
    match_timeout: 60.0
