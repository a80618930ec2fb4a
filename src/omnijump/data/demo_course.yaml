# The demo's course (the paper's Figs. 1 and 4 in one): a corridor between a 0.60 m wall and
# a 0.20 m platform, too narrow (0.44 m) for the robot (0.44 m long) to turn and face the
# platform, so it jumps on sideways; along the platform, a ledge 0.22 m higher and only
# 0.50 m deep in front of a tall wall (landing facing forward needs the robot's 0.44 m
# length, two 2 cm margins and the body's travel from touchdown to rest), so it lands on it
# side-on or turned.
omnijump_scene: 1
name: demo-course
bounds_m: {x: [-1.0, 4.4], y: [-1.2, 1.6]}
boxes:
  - center_m: [1.25, 0.54, 0.10]    # platform A, top 0.20 m
    size_m: [3.5, 0.80, 0.20]
  - center_m: [1.25, -0.40, 0.30]   # corridor wall, 0.60 m
    size_m: [3.5, 0.20, 0.60]
  - center_m: [3.25, 0.54, 0.21]    # ledge B, top 0.42 m: 0.50 m deep along x
    size_m: [0.50, 0.80, 0.42]
  - center_m: [3.60, 0.54, 0.40]    # wall behind the ledge, 0.80 m
    size_m: [0.20, 1.40, 0.80]
start: {x_m: 0.0, y_m: -0.03, yaw_rad: 0.0}
goal: {x_m: 3.25, y_m: 0.54, yaw_rad: -1.5708}
