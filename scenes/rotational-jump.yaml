# A nook on a 0.22 m platform, 0.46 m deep between the platform's edge and a tall wall, closed
# on the left by another: the robot (0.44 m long) lands only turned by about 90 deg in the air
# (the paper's rotational jump, Fig. 4).
omnijump_scene: 1
name: rotational-jump
bounds_m: {x: [-1.0, 3.0], y: [-1.5, 1.5]}
boxes:
  - center_m: [1.44, 0.0, 0.11]     # platform, top 0.22 m
    size_m: [2.0, 2.0, 0.22]
  - center_m: [1.00, 0.0, 0.30]     # back wall of the nook, 0.60 m
    size_m: [0.20, 2.0, 0.60]
  - center_m: [0.67, 0.50, 0.30]    # side wall of the nook, 0.60 m
    size_m: [0.46, 0.20, 0.60]
start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 0.67, y_m: -0.10, yaw_rad: -1.5708}
