# The plant node: ros2 run ncs_ltl plant --ros-args --params-file config/plant.yaml
# (or ncs-ltl-plant / python -m ncs_ltl.ros.plant_node with the same arguments).
# Keyed '/**' so that it applies to the node under any namespace (-r __ns:=/robot1) and any name;
# give each node its own file.
/**:
  ros__parameters:
    # abstraction file: its scenario is simulated when 'scenario' is empty; its SHA-256 must be the
    # controller's [read-only once the node runs]
    abstraction: "out/abstraction.json"
    # scenario file ('' = the one stored in the abstraction) [read-only once the node runs]
    scenario: ""
    # number of steps: states x_0 .. x_steps [in [0, 1000000]; read-only once the node runs]
    steps: 800
    # disturbance model [one of zero, uniform, vertices, adversarial; read-only once the node runs]
    disturbance: "uniform"
    # seed of the disturbance draws [in [0, 9.22337e+18]; read-only once the node runs]
    seed: 0
    # seconds per step at time_scale 1 (0 = the scenario's sampling period) [in [0, 3600]; read-only once the
    # node runs]
    step_period: 0.0
    # wall seconds per step = time_scale * step_period (0 = lockstep, as fast as possible) [in [0, 1000]; can
    # change at run time]
    time_scale: 0.0
    # seconds without a valid packet before the state is sent again [in [0.001, 3600]; can change at run time]
    packet_timeout: 2.0
    # wait until a recorder of this run hears every topic before k = 0 [read-only once the node runs]
    wait_for_recorder: true
    # seconds to wait for the controller (and recorder) before giving up [in [0.1, 86400]; can change at run
    # time]
    match_timeout: 60.0
    # consecutive transmissions without an accepted packet before the plant gives up [in [1, 1000000]; can
    # change at run time]
    max_resends: 50
    # a packet late at its step: wait, hold (the last input; real time) or auto (wait in lockstep, hold when
    # time_scale > 0) [one of auto, wait, hold; can change at run time]
    late_packet: "auto"
    # pair only with a controller serving this formula ('' = the first one that serves this abstraction)
    # [read-only once the node runs]
    formula: ""
    # pair only with this controller instance ('' = any) [read-only once the node runs]
    controller: ""
    # shared key file: authenticate every state, packet and announcement (HMAC-SHA256); '' = no authentication
    # [read-only once the node runs]
    key_file: ""
    # bag of a run whose plant died: continue that run from its last recorded step [read-only once the node
    # runs]
    resume_from: ""
    # seconds between heartbeats (and /clock) while the run lasts [in [0.01, 60]; read-only once the node
    # runs]
    heartbeat_period: 0.5
    # seconds to wait, after 'done', for a recorder of the run to close its bag [in [0, 3600]; read-only once
    # the node runs]
    done_timeout: 10.0
    # fault injection: fraction of received packets discarded as if lost [in [0, 0.99]; can change at run
    # time]
    drop_packets: 0.0
    # seed of the drop_packets draws [in [0, 9.22337e+18]; read-only once the node runs]
    drop_seed: 0
