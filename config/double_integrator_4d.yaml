# A 4-D double integrator: position and velocity in the plane, light velocity damping.
# State (px, py, vx, vy), input the acceleration. A box Z cannot be kept here (at a vertex
# whose velocity points outward the position leaves the box whatever the input), so the tube
# shape comes from an LQR feedback of the discrete model (Z: auto, see README "Tube shapes").
name: double_integrator_4d
description: >-
  xdot = Ac x + Bc u + w with x = (px, py, vx, vy), damping 0.1, h = 0.05; three 1x1x1x1
  regions (1x1 in position, velocity in [-0.5, 0.5]^2) and one obstacle.
dynamics:
  continuous:
    A: [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, -0.1, 0], [0, 0, 0, -0.1]]
    B: [[0, 0], [0, 0], [1, 0], [0, 1]]
  period: 0.05
sets:
  U: {linf: 3.0}
  W: {linf: 0.005}
  Z: auto
workspace:
  outer: {box: [[-5, 5], [-5, 5], [-2, 2], [-2, 2]]}
  obstacles:
    O1: {box: [[-1, 1], [-1, 1], [-2, 2], [-2, 2]]}
regions:
  R1: {proposition: p1, box: [[-3.5, -2.5], [-3.5, -2.5], [-0.5, 0.5], [-0.5, 0.5]]}
  R2: {proposition: p2, box: [[2.5, 3.5], [-3.5, -2.5], [-0.5, 0.5], [-0.5, 0.5]]}
  R3: {proposition: p3, box: [[-0.5, 0.5], [2.5, 3.5], [-0.5, 0.5], [-0.5, 0.5]]}
x0: [-3.0, -3.0, 0.0, 0.0]
horizon: 10
abstraction:
  seed: 0
  nominal_speed: 0.5   # units per second; the automatic choice (from B U) is far slower for a double integrator
