# The paper's rotational jump (Fig. 4), as issue 21 item 6 states it: a ledge 0.36 m deep in
# front of a tall wall, reached only along a walkway 0.44 m wide (the corridor: nothing
# beside it but a 0.40 m drop to a floor the robot cannot climb back from, deeper than any
# jump down: 0.25 m). The walkway is as wide as the robot is long: it can neither
# turn on it nor stand side-on, so it takes off facing the ledge, turned less than 20 deg
# (the issue allows 0.50 m and "about 30 deg"). The ledge is shallower than the robot is
# long, so it comes to rest on it only side-on (within about 6 deg): only a jump that turns
# some 65-115 deg in the air fits, and the sagittal and frontal planners find none.
#
# Why a walkway between drops and not a corridor between walls: in flight the robot is far
# wider and longer than its standing footprint (the hind knees reach 0.40 m behind the CoM,
# the legs spread to 0.45 m across: docs/ROBUST.md), so a body turning between walls 0.44 m
# apart strikes them with its legs; over a drop the same turn is free.
omnijump_scene: 1
name: ledge-turn
bounds_m: {x: [-0.6, 2.26], y: [-1.2, 1.2]}
ground_height_m: 0.0
boxes:
  - center_m: [0.55, 0.0, 0.20]     # walkway: x -0.60..1.70, y -0.22..0.22, top 0.40 m
    size_m: [2.30, 0.44, 0.40]
  - center_m: [1.88, 0.0, 0.30]     # ledge, top 0.60 m (0.20 m above the walkway), x 1.70..2.06
    size_m: [0.36, 2.40, 0.60]
  - center_m: [2.16, 0.0, 0.60]     # wall behind the ledge, 0.60 m above it
    size_m: [0.20, 2.40, 1.20]
start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 1.88, y_m: 0.0}
