"""The main job, end to end (``omnijump demo``): the robot, one jump, then a course.

run_demo(out, log) -> DemoResult (report, failures): `omnijump.demo.run` says what it does.
"""

from omnijump.demo.run import DemoResult, run_demo

__all__ = ["DemoResult", "run_demo"]
