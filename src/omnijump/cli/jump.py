"""``omnijump jump``: optimise one jump, print its figures, save and plot it."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omnijump.errors import InvalidInputError, check_seed

if TYPE_CHECKING:
    from omnijump.sim import Perturbation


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
    noise = parser.add_argument_group(
        "process noise (with --simulate; standard deviations, Gaussian clipped at 3 sigma)"
    )
    noise.add_argument(
        "--noise-pos-m", type=float, default=0.0, help="take-off position, along and across (m)"
    )
    noise.add_argument("--noise-yaw-rad", type=float, default=0.0, help="take-off yaw (rad)")
    noise.add_argument(
        "--noise-vel-mps", type=float, default=0.0, help="initial base velocity (m/s)"
    )
    noise.add_argument(
        "--noise-friction", type=float, default=0.0, help="relative ground friction (<= 0.3)"
    )
    noise.add_argument(
        "--noise-motor", type=float, default=0.0, help="relative motor strength (<= 0.3)"
    )
    noise.add_argument("--seed", type=int, default=0, help="seed of the noise draw")
    parser.add_argument(
        "--video", type=Path, default=None, help="animation of the simulation (.gif or .mp4)"
    )
    parser.add_argument(
        "--video-size", default="1280x720", help="the video's WIDTHxHEIGHT in pixels (1280x720)"
    )
    parser.add_argument(
        "--sim-plot", type=Path, default=None, help="tracked against planned plot (.png)"
    )
    parser.add_argument(
        "--warm-start",
        choices=("cold", "learned"),
        default="cold",
        help="initial guess: the heuristic one (cold) or the shipped learned warm start",
    )
    parser.add_argument(
        "--solver",
        choices=("ipopt", "fatrop"),
        default=None,
        help="NLP solver of the jump optimisation (default ipopt)",
    )
    parser.add_argument("--json", action="store_true", help="end with one JSON object")
    parser.set_defaults(handler=run_jump)


def run_jump(args: argparse.Namespace) -> int:
    from omnijump.jump import JumpConfig, JumpParams, JumpProblem
    from omnijump.robot import LEG_NAMES

    # JumpParams refuses values beyond physical sense (jump.params.PHYSICAL_BOUNDS); beyond
    # the documented space and within them the solver says whether the jump is feasible.
    params = JumpParams(args.h_obs, args.d_i, args.psi_i, args.d_f, args.psi_f)
    _check_outputs(args)
    changes = {"mu": args.mu, "solver": args.solver}
    config = JumpConfig(**{k: v for k, v in changes.items() if v is not None})
    sim_only = ("--video", args.video), ("--sim-plot", args.sim_plot)
    for flag, value in sim_only:
        if value is not None and not args.simulate:
            raise InvalidInputError(flag, str(value), "--simulate as well")
    perturbation = _perturbation(args)

    problem = JumpProblem(config=config)
    guess = None
    if args.warm_start == "learned":
        from omnijump.learn.warmstart import WarmStartModel

        warm = WarmStartModel.load()
        warm.check_problem(problem)
        guess = warm.guess(params)
    traj = problem.solve(params, initial_guess_x=guess)
    s = traj.to_dict()
    s["warm_start"] = args.warm_start
    print(f"jump {params.to_dict()}")
    print(f"  status          {s['status']}" + (f" ({s['reason']})" if s["reason"] else ""))
    print(
        f"  solve time      {s['solve_time_s']:.3f} s ({s['solver']}, {s['iterations']} "
        f"iterations, {args.warm_start} start, problem built in {s['build_time_s']:.2f} s)"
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
            from omnijump.sim.scene import jump_scene_boxes, jump_scene_ground_m

            sim = simulate_jump(problem.robot, traj, perturbation=perturbation)
            s |= sim.to_dict()
            outcome = "success" if sim.success else f"failure: {sim.failure_reason}"
            print(f"  simulation      {outcome} ({sim.wall_time_s:.2f} s)")
            err = sim.landing_pose_error
            print(
                f"  landing error   d_f {err['d_f_m']:+.3f} m, y {err['y_m']:+.3f} m, "
                f"psi_f {err['psi_f_rad']:+.3f} rad"
            )
            if perturbation is not None:
                d = sim.perturbation
                print(
                    f"  noise (seed {perturbation.seed})  along {d.pos_x_m[0]:+.3f} m, across "
                    f"{d.pos_y_m[0]:+.3f} m, yaw {d.yaw_rad[0]:+.3f} rad, friction x"
                    f"{d.friction_scale:.2f}"
                )
            if args.sim_plot is not None:
                from omnijump.viz.sim_plot import plot_tracking

                print(f"  tracking plot   {plot_tracking(traj, sim, args.sim_plot)}")
            if args.video is not None:
                from omnijump.viz.sim_video import parse_video_size, render_video

                t0 = time.perf_counter()
                boxes = jump_scene_boxes(params.h_obs_m)
                width, height = parse_video_size(args.video_size)
                path = render_video(
                    problem.robot, sim.t_s, sim.qpos, args.video,
                    boxes=boxes, width=width, height=height,
                    ground_height_m=jump_scene_ground_m(params.h_obs_m),
                )  # fmt: skip
                print(f"  video           {path} ({time.perf_counter() - t0:.1f} s to render)")
    if args.json:
        print(json.dumps(s))
    if args.simulate and not s.get("sim_success", False):
        return 1
    return 0 if traj.optimal else 1


def _check_outputs(args: argparse.Namespace) -> None:
    """Every output path writable, before the solve (`check_output_path`)."""
    from omnijump.files import check_output_path
    from omnijump.viz.sim_video import VIDEO_SUFFIXES, parse_video_size

    parse_video_size(args.video_size)
    outputs = [
        ("--out", args.out, (".npz",)),
        ("--plot", args.plot, (".png",)),
        ("--video", args.video, VIDEO_SUFFIXES),
        ("--sim-plot", args.sim_plot, (".png",)),
    ]
    for k, (flag, path, suffixes) in enumerate(outputs):
        if path is not None:
            others = [p for _, p, _ in outputs[:k]]
            check_output_path(
                path, flag, suffixes=suffixes, any_case=flag != "--out", inputs=others
            )


def _perturbation(args: argparse.Namespace) -> Perturbation | None:
    """The Perturbation of the flags, or None when every scale is zero.

    Perturbation validates; cli.args shows its field names as the flags the user typed.
    """
    from omnijump.sim import Perturbation  # lazily, like this module's other imports (MuJoCo)

    perturbation = Perturbation(
        pos_x_m=args.noise_pos_m,
        pos_y_m=args.noise_pos_m,
        yaw_rad=args.noise_yaw_rad,
        vel_mps=args.noise_vel_mps,
        friction_frac=args.noise_friction,
        motor_strength_frac=args.noise_motor,
        seed=args.seed,
    )
    return None if perturbation.is_zero else perturbation


EXIT_NO_JUMP = 3


def register_select(commands: Any) -> None:
    """``omnijump jump select``: reached through ``main``, which routes ``jump select`` here
    (``jump`` itself takes the five parameters as required options, not a sub-command)."""
    from omnijump.robust.select import SELECTION_METHODS

    parser = commands.add_parser(
        "jump-select",
        help="the most robust jump across one edge of a terrain (also: jump select)",
        description="Build J_T at a crossing, intersect it with the classifier's J_P and "
        "choose a jump in J_FA (default: its pole of inaccessibility). Exit code 0 with a "
        "jump, 3 when the method finds none (J_FA empty), 2 for bad input.",
    )
    parser.add_argument("input", type=Path, help="a scene (.yaml), height map (.npz) or cloud")
    parser.add_argument("--edge", type=int, required=True, help="edge index (terrain segment)")
    parser.add_argument(
        "--crossing", default=None, help="x,y of the crossing point on the edge (default: middle)"
    )
    parser.add_argument("--method", choices=SELECTION_METHODS, default="pia")
    parser.add_argument("--seed", type=int, default=0, help="seed of random-feasible")
    parser.add_argument(
        "--margin-m", type=float, default=None, help="footprint margin (default 0.02 m)"
    )
    parser.add_argument(
        "--tolerance-sigma",
        type=float,
        default=None,
        help="PIA optimality tolerance in sigmas (default 0.1)",
    )
    parser.add_argument("--out", type=Path, default=None, help="draw the slices (.png)")
    parser.add_argument(
        "--field",
        type=Path,
        default=None,
        help="classifier distance field (default: shipped; see classifier field)",
    )
    parser.add_argument(
        "--resolution", type=float, default=0.02, help="cell size (m) for scenes and clouds"
    )
    parser.add_argument("--json", action="store_true", help="end with one JSON object")
    parser.set_defaults(handler=run_select)


def run_select(args: argparse.Namespace) -> int:
    import math

    from omnijump.cli.args import parse_numbers
    from omnijump.files import check_output_path
    from omnijump.robust import (
        DEFAULT_MARGIN_M,
        DEFAULT_TOLERANCE_SIGMA,
        FeasibleField,
        JumpSelector,
    )
    from omnijump.robust.terrain_set import crossing_on_edge
    from omnijump.terrain.heightmap import check_resolution
    from omnijump.terrain.segment import segment
    from omnijump.terrain.sources import load_source

    if args.out is not None:
        check_output_path(args.out, "--out", suffixes=(".png",))
    check_seed(args.seed)  # before the field is loaded and the terrain segmented
    point = None
    if args.crossing is not None:
        x, y = parse_numbers(
            "--crossing", args.crossing, 2, "two numbers x,y (m), e.g. 1.1,0.14", limit=1e6
        )
        point = (x, y)
    source = load_source(args.input, check_resolution(args.resolution, "--resolution"))
    terrain = segment(source.heightmap)
    if not (0 <= args.edge < len(terrain.edges)) or terrain.edges[args.edge].to_surface is None:
        jumpable = [i for i, e in enumerate(terrain.edges) if e.to_surface is not None]
        raise InvalidInputError(
            "--edge",
            args.edge,
            f"the index of an edge between two surfaces: {jumpable} (see omnijump terrain segment)",
        )
    crossing = crossing_on_edge(terrain, args.edge, point)
    selector = JumpSelector(
        FeasibleField.load(args.field),
        warm=False,  # one jump: only its height's pyramids are needed
        margin_m=DEFAULT_MARGIN_M if args.margin_m is None else args.margin_m,
        tolerance_sigma=DEFAULT_TOLERANCE_SIGMA
        if args.tolerance_sigma is None
        else args.tolerance_sigma,
    )
    sel = selector.select(terrain, crossing, args.method, seed=args.seed)
    e = crossing.edge
    print(
        f"edge {args.edge}: surface {e.from_surface} ({crossing.frame.takeoff_height_m:+.3f} m) -> "
        f"surface {e.to_surface} ({crossing.frame.landing_height_m:+.3f} m), h_obs "
        f"{crossing.h_obs_m:.3f} m, crossing at ({crossing.point_world_m[0]:.3f}, "
        f"{crossing.point_world_m[1]:.3f})"
    )
    t = sel.timings_s
    line = f"J_T {t['terrain_set'] * 1e3:.1f} ms, J_FA {t['feasible_set'] * 1e3:.1f} ms"
    if sel.search is not None:
        s = sel.search
        line += (
            f", search {s.time_s * 1e3:.1f} ms ({s.boxes} boxes, proven within "
            f"{max(s.gap_sigma, 0.0):.3f} of {s.tolerance_sigma:g} sigma)"
        )
    print(line)
    if sel.params is None:
        print(f"no jump ({args.method}): {sel.reason}")
    else:
        p = sel.params
        poses = sel.poses_world()
        assert poses is not None
        print(
            f"jump ({args.method}): d_i {p.d_i_m:.3f} m, "
            f"psi_i {math.degrees(p.psi_i_rad):+.1f} deg, "
            f"d_f {p.d_f_m:.3f} m, psi_f {math.degrees(p.psi_f_rad):+.1f} deg; margin "
            f"{sel.gamma_sigma:.2f} sigma (1 sigma = {selector.noise.sigma_d_m * 100:g} cm, "
            f"{math.degrees(selector.noise.sigma_yaw_rad):g} deg)"
        )
        for name, pose in zip(("take-off", "landing"), poses, strict=True):
            print(
                f"  {name:8s} CoM ({pose[0]:.3f}, {pose[1]:.3f}) m, "
                f"yaw {math.degrees(pose[2]):+.1f} deg"
            )
    if args.out is not None:
        from omnijump.viz.pia_plot import plot_selection

        print(f"slices: {plot_selection(sel, terrain, args.out)}")
    if args.json:
        print(json.dumps(sel.to_dict()))
    return 0 if sel.found else EXIT_NO_JUMP
