# A corridor between a wall (right) and a platform (left): the robot cannot turn to face the
# platform, so it jumps sideways (the paper's lateral jump, Fig. 1).
omnijump_scene: 1
name: lateral-jump
bounds_m: {x: [-1.0, 4.0], y: [-1.5, 1.5]}
ground_height_m: 0.0
boxes:
  - center_m: [1.5, 0.54, 0.10]     # platform, top 0.20 m
    size_m: [4.0, 0.80, 0.20]
  - center_m: [1.5, -0.40, 0.30]    # wall, 0.60 m: too tall to jump onto
    size_m: [4.0, 0.20, 0.60]
start: {x_m: 0.0, y_m: -0.03, yaw_rad: 0.0}
goal: {x_m: 2.0, y_m: 0.60}
