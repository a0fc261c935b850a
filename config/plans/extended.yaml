# The thesis plan extended so that clearance, compliance and scale effects can be separated:
# both load signs on every axis and two load levels (3.434 and 6.867 N) at all 27 nodes, plus the thesis's
# load series at the centre node.
name: extended
repetitions: 1
series:
  - nodes: grid
    directions: [+u1, +u2, -u3]
    loads_n: [6.867]
  - nodes: [[220, 220, 220]]
    directions: [-u3]
    loads_n: [0.981, 1.962, 4.905, 6.867]
  - nodes: grid
    directions: [+u1, -u1, +u2, -u2, +u3, -u3]
    loads_n: [3.434, 6.867]
