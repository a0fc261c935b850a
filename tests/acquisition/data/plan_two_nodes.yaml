# Two nodes, two load directions (a quick session for the capture driver's tests).
name: two-nodes
repetitions: 1
series:
  - nodes: [[220, 220, 220], [160, 280, 220]]
    directions: [+u1, -u3]
    loads_n: [6.867]
