# General polytopes everywhere: a hexagonal tube shape Z, a diamond U given by H and b,
# a triangular W given by vertices, polygonal obstacles and regions.
name: polygons
dynamics:
  discrete:
    A: [[1.0, 0.02], [-0.02, 1.0]]
    B: [[0.1, 0.0], [0.0, 0.1]]
sets:
  U: {H: [[1, 1], [1, -1], [-1, 1], [-1, -1]], b: [4, 4, 4, 4]}
  W: {vertices: [[0.03, 0.0], [-0.02, 0.025], [-0.02, -0.025]]}
  Z: {vertices: [[1, 0], [0.5, 0.866], [-0.5, 0.866], [-1, 0], [-0.5, -0.866], [0.5, -0.866]]}
workspace:
  outer: {vertices: [[-5, -5], [5, -5], [5, 5], [-5, 5]]}
  obstacles:
    tri: {vertices: [[-1, -1.5], [1.5, -1], [0, 1.5]]}
    slab: {H: [[1, 0], [-1, 0], [0, 1], [0, -1]], b: [3.5, -2.5, 1.0, 1.0]}
regions:
  west: {proposition: pw, vertices: [[-4, -0.5], [-3.2, -0.5], [-3.2, 0.5], [-4, 0.5], [-4.3, 0]]}
  east: {proposition: pe, box: [[3.8, 4.6], [-0.4, 0.4]]}
  north: {proposition: pn, vertices: [[-0.5, 3.5], [0.5, 3.5], [0, 4.3]]}
x0: [-3.6, 0.0]
horizon: 10
abstraction: {seed: 2, planner: rrt}
