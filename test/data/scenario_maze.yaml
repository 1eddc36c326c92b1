# A maze: two walls across the workspace, each with one 1-unit gap, the gaps at opposite ends,
# so the only way from "west" to "east" winds through both (the straight segment is blocked).
name: maze
dynamics:
  discrete:
    A: [[1.0, 0.0], [0.0, 1.0]]
    B: [[0.1, 0.0], [0.0, 0.1]]
sets:
  U: {linf: 4.0}
  W: {linf: 0.02}
  Z: {linf: 1.0}
workspace:
  outer: {box: [[-6, 6], [-4, 4]]}
  obstacles:
    wall1: {box: [[-2.25, -1.75], [-4, 3]]}     # gap y in [3, 4] at the top
    wall2: {box: [[1.75, 2.25], [-3, 4]]}       # gap y in [-4, -3] at the bottom
regions:
  west: {proposition: pw, box: [[-5, -4], [-0.5, 0.5]]}
  east: {proposition: pe, box: [[4, 5], [-0.5, 0.5]]}
x0: [-4.5, 0.0]
horizon: 10
abstraction: {seed: 0, planner: rrtstar, planner_iterations: 1}   # too few for OMPL: the grid search finds the way
