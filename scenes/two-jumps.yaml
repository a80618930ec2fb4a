# The goal is on a 0.50 m platform: too high from the ground, reachable by a first jump onto
# the 0.25 m platform beside it and a second one from there.
omnijump_scene: 1
name: two-jumps
bounds_m: {x: [-1.0, 4.0], y: [-1.5, 1.5]}
boxes:
  - center_m: [1.5, 0.0, 0.125]     # first platform, top 0.25 m
    size_m: [1.0, 1.6, 0.25]
  - center_m: [2.5, 0.0, 0.25]      # second platform, top 0.50 m
    size_m: [1.0, 0.6, 0.50]
start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 2.5, y_m: 0.0}
