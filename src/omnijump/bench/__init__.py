"""Benchmarks behind ``omnijump bench ...``: medians over repeated runs, with the machine."""

from omnijump.bench.common import machine_info, median_time_s
from omnijump.bench.kinematics import bench_kinematics

__all__ = ["bench_kinematics", "machine_info", "median_time_s"]
