# Two nodes, one load each (four captures: reference, loaded, reference, loaded): the capture command's crash, fault
# and terminal tests.
name: two-nodes-one-load
repetitions: 1
series:
  - nodes: [[220, 220, 220], [160, 280, 220]]
    directions: [-u3]
    loads_n: [6.867]
