# The thesis's 27 nodes, each loaded once with 6.867 N (700 g) along -u3: a full-grid session for the tests that run a
# whole simulated session through the Aravis code path (54 captures).
name: grid-u3
repetitions: 1
series:
  - nodes: grid
    directions: [-u3]
    loads_n: [6.867]
