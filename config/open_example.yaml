# The paper's Section VI example with O2 and O3 removed (one central obstacle): the same
# dynamics, sets, regions, x0 and formulas. Used for energy figures in the open.
name: open_example
description: >-
  The paper example with obstacles O2 and O3 removed: one central obstacle,
  four 1x1 regions of interest in a 10x10 box.
dynamics:
  continuous:
    A: [[0.2, -0.3], [0.5, -0.5]]
    B: [[1.0, 0.0], [0.0, 1.0]]
  period: 0.05
sets:
  U: {linf: 6.0}     # ||u||_inf <= 6
  W: {linf: 0.15}    # ||w||_inf <= 0.15, per step of the discrete model
  Z: {linf: 1.0}     # tube shape ||z||_inf <= 1
workspace:
  outer: {box: [[-5, 5], [-5, 5]]}
  obstacles:
    O1: {box: [[-1, 1], [-1, 1]]}
regions:
  R1: {proposition: p1, box: [[-3, -2], [2, 3]]}
  R2: {proposition: p2, box: [[-4.5, -3.5], [-4.5, -3.5]]}
  R3: {proposition: p3, box: [[2, 3], [-3, -2]]}
  R4: {proposition: p4, box: [[3.5, 4.5], [3.5, 4.5]]}
x0: [-4.0, -4.0]
horizon: 10
# Abstraction settings (all optional; ncs_ltl/config.py documents each). Routes are bounded by
# planner_iterations, never by time, so the same seed gives the same file; planner_time is only a
# wall-clock guard. The knobs that move transmissions most: nominal_speed (0 = automatic),
# margin_weight and tube_weight (the communication-aware second stage).
abstraction:
  seed: 0
  planner: rrtstar
  planner_time: 0.05
