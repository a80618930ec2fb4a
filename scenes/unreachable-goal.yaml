# The goal is on a 0.60 m tower, 0.35 m above the platform beside it and 0.60 m above the
# ground: more than the largest jump (0.30 m) from everywhere, so no plan reaches it.
omnijump_scene: 1
name: unreachable-goal
bounds_m: {x: [-1.0, 4.0], y: [-1.5, 1.5]}
boxes:
  - center_m: [1.5, 0.0, 0.125]     # platform, top 0.25 m
    size_m: [1.0, 1.6, 0.25]
  - center_m: [2.5, 0.0, 0.30]      # tower, top 0.60 m
    size_m: [1.0, 1.0, 0.60]
start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 2.5, y_m: 0.0}
