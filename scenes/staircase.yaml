# Three platforms, 0.12 m apart: a jump onto each. The top step (0.36 m) is out of reach from
# the ground beside it but one step above the middle one.
omnijump_scene: 1
name: staircase
bounds_m: {x: [-1.0, 5.0], y: [-1.5, 1.5]}
boxes:
  - center_m: [1.5, 0.0, 0.06]
    size_m: [1.0, 1.2, 0.12]
  - center_m: [2.5, 0.0, 0.12]
    size_m: [1.0, 1.2, 0.24]
  - center_m: [3.5, 0.0, 0.18]
    size_m: [1.0, 1.2, 0.36]
start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 3.5, y_m: 0.0}
