"""Pictures: headless renders of the robot (plots and animations join as the pipeline grows)."""

from omnijump.viz.render import render_pose, render_qpos

__all__ = ["render_pose", "render_qpos"]
