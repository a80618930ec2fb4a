"""``omnijump plan``: a walk-and-jump plan from a start to a goal over a terrain."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from omnijump.cli.args import parse_numbers
from omnijump.errors import InvalidInputError, check_seed
from omnijump.files import check_output_path
from omnijump.plan.options import DEEP_MARGIN_SIGMA, JUMP_MODES, OMNI_SELECTIONS

EXIT_NO_PLAN = 3


def register(commands: Any) -> None:
    p = commands.add_parser(
        "plan",
        help="plan walks and jumps from start to goal (RRT-Connect, robust jumps)",
        description="Exit code 0 with a plan, 3 when none exists within the limits (the "
        "reason: unreachable, too high, time-out), 2 for bad input.",
    )
    p.add_argument("input", type=Path, help="a scene (.yaml), height map (.npz) or cloud")
    p.add_argument("--start", default=None, help="x,y,yaw (default: the scene's start)")
    p.add_argument("--goal", default=None, help="x,y (default: the scene's goal)")
    p.add_argument("--jumps", choices=JUMP_MODES, default="omni", help="which jumps to allow")
    p.add_argument(
        "--selection",
        choices=OMNI_SELECTIONS,
        default="pia",
        help="how each jump is chosen in J_FA (with --jumps omni)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--time-limit-s", type=float, default=2.0, help="for the whole search")
    p.add_argument("--max-attempts", type=int, default=24, help="coarse paths to try at most")
    p.add_argument(
        "--deep-margin-sigma",
        type=float,
        default=DEEP_MARGIN_SIGMA,
        help="a jump less deep in J_FA than this at the coarse crossing is compared with "
        "those nearer the edge's middle (0: the first crossing with a jump)",
    )
    p.add_argument(
        "--coarse-iterations",
        type=int,
        default=None,
        help="RRT-Connect iterations per attempt (default: the time limit alone); with a "
        "generous --time-limit-s the result is the same on any machine",
    )
    p.add_argument(
        "--field",
        type=Path,
        default=None,
        help="classifier distance field to plan with (default: shipped; see classifier field)",
    )
    p.add_argument("--out", type=Path, required=True, help="plan file to write (.json)")
    p.add_argument("--plot", type=Path, default=None, help="draw the plan (.png)")
    p.add_argument("--resolution", type=float, default=0.02, help="cell size (m) for scenes")
    p.add_argument("--json", action="store_true", help="end with one JSON object")
    p.set_defaults(handler=run_plan)


def _numbers(text: str, flag: str, n: int) -> tuple[float, ...]:
    return parse_numbers(flag, text, n, f"{n} comma-separated numbers")


def _pose3(v: tuple[float, ...]) -> tuple[float, float, float]:
    return (v[0], v[1], v[2])


def _point(v: tuple[float, ...]) -> tuple[float, float]:
    return (v[0], v[1])


def run_plan(args: argparse.Namespace) -> int:
    # Planning loads OMPL, the classifier and shapely: not at ``omnijump --help``.
    from omnijump.plan import PlanOptions, PlanSettings, plan_scene, selection_method
    from omnijump.robust import JumpSelector
    from omnijump.robust.physical import FeasibleField
    from omnijump.terrain.heightmap import check_resolution
    from omnijump.terrain.segment import segment
    from omnijump.terrain.sources import load_source

    check_output_path(args.out, "--out", suffixes=(".json",), any_case=False)
    if args.plot is not None:
        check_output_path(args.plot, "--plot", suffixes=(".png",), inputs=(args.out,))
    if not (math.isfinite(args.time_limit_s) and 0 < args.time_limit_s <= 600):
        raise InvalidInputError("--time-limit-s", args.time_limit_s, "seconds in (0, 600]")
    check_seed(args.seed)  # before the map is loaded
    source = load_source(args.input, check_resolution(args.resolution, "--resolution"))
    scene = source.scene
    start = None if args.start is None else _pose3(_numbers(args.start, "--start", 3))
    if start is None and scene is None:
        raise InvalidInputError("--start", None, "x,y,yaw (this input has no start of its own)")
    goal = None if args.goal is None else _point(_numbers(args.goal, "--goal", 2))
    if goal is None and (scene is None or scene.goal is None):
        raise InvalidInputError("--goal", None, "x,y (this input has no goal of its own)")
    method = selection_method(args.jumps, args.selection)
    options = PlanOptions(
        PlanSettings(
            method,
            args.seed,
            args.time_limit_s,
            max_attempts=args.max_attempts,
            coarse_iterations=args.coarse_iterations,
            deep_margin_sigma=args.deep_margin_sigma,
        ),
        start=start,
        goal_xy=goal,
    )
    # The classifier decides which heights are jumped: the shipped one, jumps up only.
    selector = JumpSelector(FeasibleField.load(args.field)) if args.field is not None else None
    terrain = segment(source.heightmap)
    name = scene.name if scene is not None else args.input.stem
    result = plan_scene(scene, options, terrain=terrain, selector=selector, scene_name=name)
    summary: dict[str, Any] = {
        "found": result.found,
        "planning_time_s": round(result.planning_time_s, 5),
        "attempts": result.attempts,
        "jumps": None,
        "path_length_m": None,
        "reason": result.reason,
    }
    if result.plan is None:
        # An older plan left at --out would be taken for this one's and executed.
        stale = args.out.is_file()
        if stale:
            args.out.unlink()
        print(
            f"no plan ({args.jumps} jumps): {result.reason}"
            + (f" (removed the older {args.out})" if stale else "")
        )
        if args.json:
            print(json.dumps(summary))
        return EXIT_NO_PLAN
    plan = result.plan
    out = plan.save(args.out)
    summary.update(jumps=plan.jumps, path_length_m=round(plan.path_length_m, 4), out=str(out))
    print(
        f"plan: {plan.jumps} jumps, {plan.path_length_m:.2f} m, "
        f"{result.planning_time_s * 1e3:.0f} ms, {result.attempts} attempts: {out}"
    )
    for seg in plan.segments:
        d = seg.to_dict()
        if d["type"] == "jump":
            p = d["params"]
            print(
                f"  jump {d['from_surface']} -> {d['to_surface']}: h_obs {p['h_obs_m']:.3f} m, "
                f"d_i {p['d_i_m']:.3f}, psi_i {math.degrees(p['psi_i_rad']):+.0f} deg, d_f "
                f"{p['d_f_m']:.3f}, psi_f {math.degrees(p['psi_f_rad']):+.0f} deg, gamma "
                f"{d['gamma_sigma']:.2f} sigma"
            )
        else:
            print(f"  walk on surface {d['surface']}: {len(d['waypoints'])} waypoints")
    if args.plot is not None:
        from omnijump.viz.plan_plot import plot_plan  # matplotlib: only when drawing

        print(f"plot: {plot_plan(terrain, plan, args.plot, result.coarse)}")
    if args.json:
        print(json.dumps(summary))
    return 0
