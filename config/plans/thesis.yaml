# The thesis's own campaign (section 5.1): 27 nodes x (+u1, +u2, -u3) x 6.867 N (700 g over a pulley),
# plus the load series 0.981 / 1.962 / 4.905 / 6.867 N along -u3 at the centre node (220, 220, 220) mm.
name: thesis
repetitions: 1
series:
  - nodes: grid
    directions: [+u1, +u2, -u3]
    loads_n: [6.867]
  - nodes: [[220, 220, 220]]
    directions: [-u3]
    loads_n: [0.981, 1.962, 4.905, 6.867]   # 6.867 N is already measured above and is not repeated
