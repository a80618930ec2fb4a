"""``omnijump jump``: optimise one jump, print its figures, save and plot it."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from omnijump.errors import InvalidInputError


def register(commands: Any) -> None:
    parser = commands.add_parser("jump", help="optimise one jump (the paper's eq. 4)")
    parser.add_argument("--h-obs", type=float, required=True, help="height difference h_obs (m)")
    parser.add_argument("--d-i", type=float, required=True, help="CoM distance before the edge (m)")
    parser.add_argument(
        "--psi-i", type=float, required=True, help="initial yaw vs edge normal (rad)"
    )
    parser.add_argument("--d-f", type=float, required=True, help="CoM distance past the edge (m)")
    parser.add_argument("--psi-f", type=float, required=True, help="final yaw (rad)")
    parser.add_argument("--mu", type=float, default=None, help="friction coefficient (0.5..0.7)")
    parser.add_argument("--out", type=Path, default=None, help="save the trajectory (.npz)")
    parser.add_argument("--plot", type=Path, default=None, help="plot the trajectory (.png)")
    parser.add_argument(
        "--simulate", action="store_true", help="also execute the jump in MuJoCo and judge it"
    )
    parser.add_argument("--json", action="store_true", help="end with one JSON object")
    parser.set_defaults(handler=run_jump)


def run_jump(args: argparse.Namespace) -> int:
    from omnijump.jump import PARAM_RANGES, JumpConfig, JumpParams, JumpProblem
    from omnijump.robot import LEG_NAMES

    params = JumpParams(args.h_obs, args.d_i, args.psi_i, args.d_f, args.psi_f)
    for flag, name in zip(
        ("--h-obs", "--d-i", "--psi-i", "--d-f", "--psi-f"), PARAM_RANGES, strict=True
    ):
        lo, hi = PARAM_RANGES[name]
        value = getattr(params, name)
        # Beyond the documented space is allowed (the solver says whether it is feasible),
        # but not beyond physical sense.
        if name.startswith("d_") and value <= 0:
            raise InvalidInputError(flag, value, f"a positive distance (documented {lo}..{hi})")
    if args.out is not None and args.out.suffix != ".npz":
        raise InvalidInputError("--out", str(args.out), "a file name ending in .npz")
    if args.plot is not None and args.plot.suffix.lower() != ".png":
        raise InvalidInputError("--plot", str(args.plot), "a file name ending in .png")
    config = JumpConfig() if args.mu is None else JumpConfig(mu=args.mu)

    problem = JumpProblem(config=config)
    traj = problem.solve(params)
    s = traj.summary()
    print(f"jump {params.as_dict()}")
    print(f"  status          {s['status']}" + (f" ({s['reason']})" if s["reason"] else ""))
    print(
        f"  solve time      {s['solve_time_s']:.3f} s ({s['iterations']} iterations, "
        f"problem built in {s['build_time_s']:.2f} s)"
    )
    if traj.n_knots:
        check = traj.check(problem.robot, config)
        s["check"] = {k: float(v) for k, v in check.__dict__.items()}
        peak = s["peak_torque_nm"]
        print(f"  flight time     {s['flight_time_s']:.3f} s")
        print(f"  peak torque     abad {peak[0]:.1f}, hip {peak[1]:.1f}, knee {peak[2]:.1f} N m")
        per_joint = s["peak_torque_per_joint_nm"]
        for leg, k in zip(LEG_NAMES, range(0, 12, 3), strict=True):
            print(f"    {leg}            " + " / ".join(f"{x:5.1f}" for x in per_joint[k : k + 3]))
        print(f"  self-check      worst residual {check.worst():.1e}")
        if args.out is not None:
            print(f"  saved           {traj.save(args.out).resolve()}")
        if args.plot is not None:
            from omnijump.viz.jump_plot import plot_jump

            print(f"  plot            {plot_jump(traj, args.plot)}")
        if args.simulate:
            from omnijump.sim.jump_sim import simulate_jump

            t0 = time.perf_counter()
            sim = simulate_jump(problem.robot, traj)
            s |= sim.summary() | {"sim_wall_time_s": time.perf_counter() - t0}
            outcome = "success" if sim.success else f"failure: {sim.failure_reason}"
            print(f"  simulation      {outcome} ({s['sim_wall_time_s']:.2f} s)")
            err = sim.landing_pose_error
            print(
                f"  landing error   d_f {err['d_f_m']:+.3f} m, y {err['y_m']:+.3f} m, "
                f"psi_f {err['psi_f_rad']:+.3f} rad"
            )
    if args.json:
        print(json.dumps(s))
    if args.simulate and not s.get("sim_success", False):
        return 1
    return 0 if traj.optimal else 1
