# A node beyond the device's workspace (160 to 280 mm): refused before anything is captured.
name: outside
repetitions: 1
series:
  - nodes: [[220, 220, 220], [320, 220, 220]]
    directions: [-u3]
    loads_n: [6.867]
