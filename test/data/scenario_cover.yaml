# A long thin start region next to an obstacle: one square tube cannot contain it
# without touching the obstacle, so the abstraction needs Remark 2's cover.
name: cover
dynamics:
  discrete:
    A: [[1.0, 0.0], [0.0, 1.0]]
    B: [[0.1, 0.0], [0.0, 0.1]]
sets:
  U: {linf: 4.0}
  W: {linf: 0.02}
  Z: {linf: 1.0}
workspace:
  outer: {box: [[-5, 5], [-5, 5]]}
  obstacles:
    O1: {box: [[-4.5, -1.5], [0.4, 1.0]]}
regions:
  thin: {proposition: pthin, box: [[-4, -2], [-0.2, 0.2]]}
  goal: {proposition: pgoal, box: [[2, 4], [-1, 1]]}
x0: [-3.0, 0.0]
horizon: 10
abstraction: {seed: 1, planner: rrtconnect}
