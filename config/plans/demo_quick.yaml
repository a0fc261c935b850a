# The demo's reduced plan (`stiffscope demo --quick`, for CI): 8 of the thesis's 27 nodes x (+u1, +u2, -u3) x 6.867 N,
# plus the load series 0.981 / 1.962 / 4.905 N along -u3 at the centre node. Chosen: corners and faces of the grid
# that keep every axis's lever changing, so that the joint candidates stay separable.
name: demo-quick
repetitions: 1
series:
  - nodes: [[200, 200, 200], [240, 200, 200], [200, 240, 200], [200, 200, 240], [240, 240, 240],
            [220, 220, 220], [220, 200, 240], [200, 240, 240]]
    directions: [+u1, +u2, -u3]
    loads_n: [6.867]
  - nodes: [[220, 220, 220]]
    directions: [-u3]
    loads_n: [0.981, 1.962, 4.905]
