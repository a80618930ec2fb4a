# A ledge 0.36 m deep in front of a tall wall, reached only through a corridor 0.44 m wide
# (the paper's rotational jump, Fig. 4, as issue 21 item 6 states it). The corridor is as
# wide as the robot is long: the robot can neither turn in it nor stand side-on, so it takes
# off facing the ledge, turned less than 20 deg (the issue allows 0.50 m and "about 30 deg").
# The ledge is shallower than the robot is long, so it comes to rest on it only side-on
# (within about 6 deg): only a jump that turns some 65-115 deg in the air fits, and the
# sagittal and frontal planners find none. The corridor's walls stop 0.20 m short of the
# ledge, the least room (0.18 m with J_T's 2 cm margins, rounded up) in which the body
# turning over the edge clears them; the gap is too shallow to stand in.
omnijump_scene: 1
name: ledge-turn
bounds_m: {x: [-1.0, 2.26], y: [-1.2, 1.2]}
ground_height_m: 0.0
boxes:
  - center_m: [1.00, 0.71, 0.30]    # corridor wall (left), 0.60 m, to the map's side
    size_m: [1.00, 0.98, 0.60]
  - center_m: [1.00, -0.71, 0.30]   # corridor wall (right): the corridor is y -0.22..0.22
    size_m: [1.00, 0.98, 0.60]
  - center_m: [1.88, 0.0, 0.10]     # ledge, top 0.20 m, x 1.70..2.06: 0.36 m deep
    size_m: [0.36, 2.40, 0.20]
  - center_m: [2.16, 0.0, 0.40]     # wall behind the ledge, 0.80 m
    size_m: [0.20, 2.40, 0.80]
start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 1.88, y_m: 0.0}
