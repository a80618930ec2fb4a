# Issue 22's course: up two platforms and back down to a goal on the ground. From the
# ground a 0.15 m jump onto the first platform, another 0.15 m onto the second (top 0.30 m),
# then down 0.15 m onto the third and 0.15 m down to the ground beyond it. Every platform is
# 1.6 m wide and its neighbours span it, so there is no way round: the course is crossed by
# two jumps up and two jumps down (no step is shallow enough to walk, 4 cm).
omnijump_scene: 1
name: up-and-down
bounds_m: {x: [-1.0, 4.6], y: [-1.2, 1.2]}
boxes:
  - center_m: [1.0, 0.0, 0.075]     # first platform, x 0.6..1.4, top 0.15 m
    size_m: [0.8, 2.4, 0.15]
  - center_m: [1.8, 0.0, 0.15]      # second platform, x 1.4..2.2, top 0.30 m
    size_m: [0.8, 2.4, 0.30]
  - center_m: [2.6, 0.0, 0.075]     # third platform, x 2.2..3.0, top 0.15 m
    size_m: [0.8, 2.4, 0.15]
start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 3.8, y_m: 0.0}
