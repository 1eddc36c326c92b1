# The plant node: ros2 run ncs_ltl plant --ros-args --params-file config/plant.yaml
# (or ncs-ltl-plant / python -m ncs_ltl.ros.plant_node with the same arguments).
plant:
  ros__parameters:
    # abstraction file: its scenario is simulated when 'scenario' is empty (and the adversary needs it)
    abstraction: "out/abstraction.json"
    # scenario file ('' = the one stored in the abstraction)
    scenario: ""
    # number of steps: states x_0 .. x_steps
    steps: 800
    # disturbance model: zero, uniform, vertices, adversarial
    disturbance: "uniform"
    # seed of the disturbance draws
    seed: 0
    # seconds per step at time_scale 1 (0 = the scenario's sampling period)
    step_period: 0.0
    # wall seconds per step = time_scale * step_period (0 = lockstep, as fast as possible)
    time_scale: 0.0
    # seconds without a valid packet before the state is sent again
    packet_timeout: 2.0
    # wait until a recorder has matched every topic before k = 0
    wait_for_recorder: true
    # seconds to wait for the controller (and recorder) before giving up
    match_timeout: 60.0
    # consecutive transmissions without an accepted packet before the plant gives up
    max_resends: 50
    # a packet late at its step: wait, hold (the last input; real time) or auto (wait in lockstep, hold when time_scale > 0)
    late_packet: "auto"
    # fault injection: fraction of received packets discarded as if lost
    drop_packets: 0.0
    # seed of the drop_packets draws
    drop_seed: 0
