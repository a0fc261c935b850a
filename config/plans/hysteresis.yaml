# The extended plan plus loading/unloading series, so that joint friction (hysteresis) can be told from a clearance or
# a compliance error: at four grid nodes, along +u1, +u2 and -u3, the weights 250 / 500 / 750 g (2.453 / 4.905 /
# 7.358 N) are added one after the other and then removed (captures at 2.453, 4.905, 7.358 N loading and 4.905,
# 2.453 N unloading). The levels differ from the other series' so the load path is not broken by a shared entry.
name: hysteresis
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
  - nodes: [[160, 160, 160], [280, 280, 280], [160, 280, 220], [280, 160, 220]]
    directions: [+u1, +u2, -u3]
    loads_n: [2.453, 4.905, 7.358]
    unloading: true
