"""omnijump: quadruped motion planning through multi-level terrain with omnidirectional jumps.

An implementation of Chignoli, Morozov and Kim, "Rapid and Reliable Quadruped Motion Planning
with Omnidirectional Jumping", on the MIT Mini Cheetah simulated in MuJoCo.

Entry points:

- :func:`omnijump.robot.load_robot` loads the Mini Cheetah model (the packaged MJCF).
- :class:`omnijump.robot.SymbolicKinematics` builds CasADi functions of that model: CoM, feet,
  collision points, leg Jacobians and centroidal angular momentum.
"""

import os

# MuJoCo chooses its OpenGL back-end when it is first imported. omnijump renders headless
# (servers, CI), so default to EGL unless the user chose a back-end; importing mujoco before
# omnijump bypasses this default.
os.environ.setdefault("MUJOCO_GL", "egl")

from omnijump.errors import (
    InvalidInputError,
    OmnijumpError,
    RenderError,
    RobotModelError,
)

__version__ = "0.1.0"

__all__ = [
    "InvalidInputError",
    "OmnijumpError",
    "RenderError",
    "RobotModelError",
    "__version__",
]
