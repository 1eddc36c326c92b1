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
    # exit when the plant announces the end of the run
    exit_on_done: true
