# The paper's Section VI example (Hashimoto, Adachi, Dimarogonas), on the
# project's own workspace (the paper's free-space figure is lost).
name: paper_example
description: >-
  xdot = Ac x + Bc u + w, zero-order hold h = 0.05; four 1x1 regions of
  interest in a 10x10 box with three obstacles.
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
    O2: {box: [[-2, -1], [-5, -2]]}
    O3: {box: [[1, 2], [2, 5]]}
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
