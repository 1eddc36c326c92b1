# 16 regions of interest on a 4 x 4 grid in [-10, 10]^2 with five obstacles, and the example's
# dynamics (paper Section VI). Regions are 1 x 1, centred at (x, y) with x, y in {-7.5, -2.5, 2.5, 7.5},
# numbered row by row from the bottom left. Far from the origin the drift Ac x is strong: where
# |Ac x|_inf exceeds the nominal's share of U (R3, R4, R8, R9, R13, R14) the state cannot be held.
name: grid16
description: >-
  The example's dynamics on a 20 x 20 workspace, 16 regions on a 4 x 4 grid, four blocks between
  neighbouring regions and one in the centre.
dynamics:
  continuous:
    A: [[0.2, -0.3], [0.5, -0.5]]
    B: [[1.0, 0.0], [0.0, 1.0]]
  period: 0.05
sets:
  U: {linf: 6.0}
  W: {linf: 0.15}
  Z: {linf: 1.0}
workspace:
  outer: {box: [[-10, 10], [-10, 10]]}
  obstacles:
    O1: {box: [[-5.5, -4.5], [-8.5, -6.5]]}
    O2: {box: [[4.5, 5.5], [1.5, 3.5]]}
    O3: {box: [[-1, 1], [-1, 1]]}
    O4: {box: [[-8.5, -6.5], [4.5, 5.5]]}
    O5: {box: [[1.5, 3.5], [-5.5, -4.5]]}
regions:
  R1: {proposition: p1, box: [[-8.0, -7.0], [-8.0, -7.0]]}
  R2: {proposition: p2, box: [[-3.0, -2.0], [-8.0, -7.0]]}
  R3: {proposition: p3, box: [[2.0, 3.0], [-8.0, -7.0]]}
  R4: {proposition: p4, box: [[7.0, 8.0], [-8.0, -7.0]]}
  R5: {proposition: p5, box: [[-8.0, -7.0], [-3.0, -2.0]]}
  R6: {proposition: p6, box: [[-3.0, -2.0], [-3.0, -2.0]]}
  R7: {proposition: p7, box: [[2.0, 3.0], [-3.0, -2.0]]}
  R8: {proposition: p8, box: [[7.0, 8.0], [-3.0, -2.0]]}
  R9: {proposition: p9, box: [[-8.0, -7.0], [2.0, 3.0]]}
  R10: {proposition: p10, box: [[-3.0, -2.0], [2.0, 3.0]]}
  R11: {proposition: p11, box: [[2.0, 3.0], [2.0, 3.0]]}
  R12: {proposition: p12, box: [[7.0, 8.0], [2.0, 3.0]]}
  R13: {proposition: p13, box: [[-8.0, -7.0], [7.0, 8.0]]}
  R14: {proposition: p14, box: [[-3.0, -2.0], [7.0, 8.0]]}
  R15: {proposition: p15, box: [[2.0, 3.0], [7.0, 8.0]]}
  R16: {proposition: p16, box: [[7.0, 8.0], [7.0, 8.0]]}
x0: [-7.5, -7.5]
horizon: 10
abstraction:
  seed: 0
  planner: rrtstar
  nominal_speed: 1.5   # units per second, twice the automatic choice: the routes here are up to 25 long
