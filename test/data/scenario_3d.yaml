# A small 3-D scenario (n = m = 3) so that nothing in the abstraction assumes the plane.
name: three_d
dynamics:
  continuous:
    A: [[0.1, -0.2, 0.0], [0.2, 0.1, 0.0], [0.0, 0.0, -0.1]]
    B: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
  period: 0.05
sets:
  U: {linf: 6.0}
  W: {linf: 0.1}
  Z: {linf: 1.0}
workspace:
  outer: {box: [[-4, 4], [-4, 4], [-4, 4]]}
  obstacles:
    O1: {box: [[-1, 1], [-1, 1], [-4, 4]]}
regions:
  A: {proposition: pa, box: [[-3.5, -2.5], [-3.5, -2.5], [-0.5, 0.5]]}
  B: {proposition: pb, box: [[2.5, 3.5], [2.5, 3.5], [-0.5, 0.5]]}
  C: {proposition: pc, vertices: [[2.5, -3.5, 2.0], [3.5, -3.5, 2.0], [3.0, -2.5, 2.0], [3.0, -3.0, 3.0]]}
x0: [-3.0, -3.0, 0.0]
horizon: 10
abstraction: {seed: 3, planner: rrtconnect}
