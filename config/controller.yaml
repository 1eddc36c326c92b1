# The controller node: ros2 run ncs_ltl controller --ros-args --params-file config/controller.yaml
# (or ncs-ltl-controller / python -m ncs_ltl.ros.controller_node with the same arguments).
# Keyed '/**' so that it applies to the node under any namespace (-r __ns:=/robot1) and any name;
# give each node its own file.
/**:
  ros__parameters:
    # follow the plant's /clock (ROS time = the run's sim time t_k = k h), as simulation nodes do
    use_sim_time: true
    # abstraction file written by 'ncs-ltl abstract' [not empty; read-only once the node runs]
    abstraction: "out/abstraction.json"
    # scenario file to check the abstraction against ('' = the one stored in it) [read-only once the node
    # runs]
    scenario: ""
    # LTL formula (Spot syntax) to plan for, or phi1/phi2/phi3; set while the run goes on, a task switch:
    # re-planned from the region the robot is heading to, or refused with the reason [not empty; can change at
    # run time]
    formula: "G(F p1 & F p2 & F p3 & F p4)"
    # plan file (JSON with prefix and cycle, as 'ncs-ltl plan --json' prints); '' = plan the formula; set
    # while the run goes on, a switch to that plan (it must start in the region the robot is heading to) [can
    # change at run time]
    plan: ""
    # prediction horizon H (0 = the scenario's; 1 = periodic) [in [0, 200]; read-only once the node runs]
    horizon: 0
    # packet inputs: 'interpolation' (the paper's Algorithm 1) or 'optimized' (an LP picks inputs for the
    # longest silence; same trigger test and guarantee) [one of interpolation, optimized; read-only once the
    # node runs]
    strategy: "interpolation"
    # what a planned formula minimises: 'transmissions' (its cycle's sends per lap, then the prefix's),
    # 'steps' (the transitions' L), 'hops' (the paper's fewest regions); not used with a plan file [one of
    # transmissions, steps, hops; read-only once the node runs]
    cost: "transmissions"
    # exit when the plant announces the end of the run [can change at run time]
    exit_on_done: true
    # join a run already under way (a controller restarted mid-run), not a waiting plant [read-only once the
    # node runs]
    resume: false
    # with resume: the run's task switches so far, from its bag (the recorder's folder or .mcap) or a JSON
    # list of switch records; '' = the bag the run's recorder announced [read-only once the node runs]
    switch_history: ""
    # pair only with the plant of this run ('' = the first plant that fits) [read-only once the node runs]
    run_id: ""
    # shared key file: authenticate every state, packet and announcement (HMAC-SHA256); '' = no authentication
    # [read-only once the node runs]
    key_file: ""
    # seconds without a state, announcement or heartbeat of the plant before exiting [in [0.1, 3600]; can
    # change at run time]
    plant_timeout: 5.0
    # seconds to wait for a plant to pair with before exiting [in [0.1, 86400]; can change at run time]
    match_timeout: 60.0
    # seconds to wait, after the end of the run, for a recorder to close its bag [in [0, 3600]; read-only once
    # the node runs]
    done_timeout: 10.0
    # fault injection: fraction of received states discarded as if lost [in [0, 0.99]; can change at run time]
    drop_states: 0.0
    # seed of the drop_states draws [in [0, 9.22337e+18]; read-only once the node runs]
    drop_seed: 0
    # coordinates the scene and the run are drawn on, for n > 2: two or three of x1 .. xn, as 'x1,x3' ('' =
    # the first two) [read-only once the node runs]
    projection: ""
    # publish the scene (ncs/scene: the workspace, the plan's tubes and nominals) [read-only once the node
    # runs]
    visualization: true
