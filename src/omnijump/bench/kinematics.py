"""``omnijump bench kinematics``: cost of building and evaluating the symbolic model.

The jump optimisation evaluates these functions (and their derivatives) at every node of
every iteration, so their cost bounds how fast a jump can be solved.
"""

from __future__ import annotations

import time
from functools import partial
from typing import Any

import numpy as np

from omnijump.bench.common import machine_info, median_time_s
from omnijump.errors import check_count, check_seed
from omnijump.robot import SymbolicKinematics, load_robot
from omnijump.robot.checks import random_state


def bench_kinematics(repeats: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Median times (microseconds) of each CasADi function, numeric inputs, one state."""
    check_count("repeats", repeats, 10, 1_000_000)
    robot = load_robot()
    results: dict[str, Any] = {"machine": machine_info(), "repeats": repeats, "layouts": {}}
    for layout in ("quaternion", "euler"):
        t0 = time.perf_counter()
        kin = SymbolicKinematics(robot, layout)
        build_s = time.perf_counter() - t0
        s = random_state(kin, np.random.default_rng(check_seed(seed)))
        functions: dict[str, tuple[Any, tuple[Any, ...]]] = {
            "com_pos": (kin.com_pos, (s.q,)),
            "foot_pos": (kin.foot_pos, (s.q,)),
            "leg_jacobian": (kin.leg_jacobian, (s.q,)),
            "foot_jacobian": (kin.foot_jacobian, (s.q,)),
            "collision_points": (kin.collision_points, (s.q,)),
            "centroidal_momentum": (kin.centroidal_momentum, (s.q, s.v)),
        }
        results["layouts"][layout] = {
            "build_ms": build_s * 1e3,
            # Python-call wall time: includes CasADi's per-call overhead, absent inside a solver.
            "eval_us": {
                name: median_time_s(partial(f, *a), repeats) * 1e6
                for name, (f, a) in functions.items()
            },
            # Machine-independent cost: instructions of CasADi's SX virtual machine.
            "instructions": {name: int(f.n_instructions()) for name, (f, _) in functions.items()},
        }
    return results


def format_kinematics(results: dict[str, Any]) -> str:
    lines = [f"symbolic kinematics, median of {results['repeats']} calls (numeric inputs)"]
    for layout, r in results["layouts"].items():
        lines.append(f"  {layout}: build {r['build_ms']:.1f} ms")
        lines.extend(
            f"    {name:<20} {us:8.1f} us  {r['instructions'][name]:6d} SX instructions"
            for name, us in r["eval_us"].items()
        )
    m = results["machine"]
    lines.append(
        f"  machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['date_utc']}"
    )
    return "\n".join(lines)
