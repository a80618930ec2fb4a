# A platform turned 30 deg: its edges are not aligned with the map's grid.
omnijump_scene: 1
name: rotated-platform
bounds_m: {x: [-1.0, 3.0], y: [-1.5, 1.5]}
boxes:
  - center_m: [1.3, 0.2, 0.09]      # top 0.18 m
    size_m: [1.2, 0.8, 0.18]
    yaw_rad: 0.5236
start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 1.3, y_m: 0.2}
