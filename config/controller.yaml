# The controller node: ros2 run ncs_ltl controller --ros-args --params-file config/controller.yaml
controller:
  ros__parameters:
    # abstraction file written by 'ncs-ltl abstract'
    abstraction: "out/abstraction.json"
    # scenario file to check the abstraction against ('' = the one stored in it)
    scenario: ""
    # LTL formula (Spot syntax) to plan for, or phi1/phi2/phi3
    formula: "G(F p1 & F p2 & F p3 & F p4)"
    # plan file (JSON with prefix and cycle, as 'ncs-ltl plan --json' prints); '' = plan the formula
    plan: ""
    # prediction horizon H (0 = the scenario's; 1 = periodic)
    horizon: 0
    # packet inputs: interpolation (the paper's Algorithm 1) or optimized (an LP picks the inputs for the
    # longest silence under the same trigger test; same guarantee, fewer transmissions)
    strategy: "interpolation"
    # what a planned formula minimises: transmissions (its cycle's sends per lap, then the prefix's),
    # steps (the transitions' L), hops (the paper's fewest regions); not used with a plan file
    cost: "transmissions"
    # exit when the plant announces the end of the run
    exit_on_done: true
    # accept a first state at any step (a controller restarted mid-run), not only k = 0
    resume: false
    # fault injection: fraction of received states discarded as if lost
    drop_states: 0.0
    # seed of the drop_states draws
    drop_seed: 0
