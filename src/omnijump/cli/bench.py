"""``omnijump bench ...``: speed and accuracy benchmarks, recorded in docs/BENCHMARKS.md."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def register(commands: Any) -> None:
    group = commands.add_parser("bench", help="run a benchmark and print its figures")
    sub = group.add_subparsers(title="benchmarks", metavar="BENCHMARK", required=True)
    kin = sub.add_parser("kinematics", help="build and evaluation time of the symbolic model")
    kin.add_argument("--repeats", type=int, default=2000, help="timed calls per function")
    kin.add_argument("--json", action="store_true", help="end with one JSON object of results")
    kin.set_defaults(handler=run_kinematics)
    to = sub.add_parser("to", help="solve time and success rate of the jump optimisation")
    to.add_argument(
        "--samples", type=int, default=50, help="core-region jumps besides the 5 references"
    )
    to.add_argument("--seed", type=int, default=0, help="seed of the core-region samples")
    to.add_argument("--n-takeoff", type=int, default=None, help="take-off knots (default 8)")
    to.add_argument("--n-flight", type=int, default=None, help="flight intervals (default 8)")
    to.add_argument(
        "--mu-strategy",
        choices=("monotone", "adaptive"),
        default=None,
        help="IPOPT barrier update (default monotone)",
    )
    to.add_argument(
        "--hessian",
        choices=("exact", "limited-memory"),
        default=None,
        help="IPOPT Hessian (default exact)",
    )
    to.add_argument(
        "--torque-fraction",
        type=float,
        default=None,
        help="share of the torque clamp and battery voltage the plan may use",
    )
    to.add_argument("--json", action="store_true", help="end with one JSON object of results")
    to.set_defaults(handler=run_to)
    sim = sub.add_parser("sim", help="how many optimal jumps the simulated robot lands")
    sim.add_argument(
        "--samples", type=int, default=50, help="core-region jumps besides the 5 references"
    )
    sim.add_argument("--seed", type=int, default=0, help="seed of the core-region samples")
    sim.add_argument(
        "--noise",
        default=None,
        metavar="SPEC",
        help="also run each jump once with process noise: 'typical' or FIELD=SIGMA,... "
        "(fields of ProcessNoise: pos_along_m, pos_across_m, yaw_rad, vel_mps, friction_frac, "
        "motor_strength_frac)",
    )
    sim.add_argument("--json", action="store_true", help="end with one JSON object of results")
    sim.set_defaults(handler=run_sim)
    ter = sub.add_parser("terrain", help="time and accuracy of terrain segmentation (6 m x 6 m)")
    ter.add_argument("--repeats", type=int, default=20, help="timed segmentations")
    ter.add_argument("--resolution", type=float, default=0.02, help="cell size (m)")
    ter.add_argument("--scene", type=Path, default=None, help="a scene file instead of the field")
    ter.add_argument("--scan", action="store_true", help="also scan, grid and segment the scene")
    ter.add_argument("--json", action="store_true", help="end with one JSON object of results")
    ter.set_defaults(handler=run_terrain)


def run_kinematics(args: argparse.Namespace) -> int:
    from omnijump.bench.kinematics import bench_kinematics, format_kinematics

    results = bench_kinematics(repeats=args.repeats)
    print(format_kinematics(results))
    if args.json:
        print(json.dumps(results))
    return 0


def run_to(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from omnijump.bench.to import bench_to, format_to
    from omnijump.jump import JumpConfig

    changes = {
        "n_takeoff": args.n_takeoff,
        "n_flight": args.n_flight,
        "mu_strategy": args.mu_strategy,
        "hessian_approximation": args.hessian,
        "torque_limit_fraction": args.torque_fraction,
    }
    config = replace(JumpConfig(), **{k: v for k, v in changes.items() if v is not None})
    results = bench_to(samples=args.samples, seed=args.seed, config=config)
    print(format_to(results))
    if args.json:
        print(json.dumps(results))
    return 0


def run_sim(args: argparse.Namespace) -> int:
    from omnijump.bench.sim import bench_sim, format_sim

    noise = None if args.noise is None else parse_noise(args.noise)
    results = bench_sim(samples=args.samples, seed=args.seed, noise=noise)
    print(format_sim(results))
    if args.json:
        print(json.dumps(results))
    return 0


def parse_noise(spec: str) -> Any:
    """'typical' or 'field=sigma,...' -> ProcessNoise (seed 0; jump i uses seed i)."""
    from dataclasses import fields

    from omnijump.errors import InvalidInputError
    from omnijump.sim.jump_sim import ProcessNoise

    if spec.strip() == "typical":
        return ProcessNoise.typical(seed=0)
    names = {f.name for f in fields(ProcessNoise)} - {"seed"}
    values: dict[str, float] = {}
    for item in spec.split(","):
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in names:
            raise InvalidInputError(
                "--noise", item, f"'typical' or FIELD=SIGMA with FIELD one of {sorted(names)}"
            )
        try:
            values[name] = float(text)
        except ValueError:
            raise InvalidInputError("--noise", item, "a number after '='") from None
    return ProcessNoise(**values)  # type: ignore[arg-type]  # float fields only, no seed


def run_terrain(args: argparse.Namespace) -> int:
    from omnijump.bench.terrain import bench_terrain, format_terrain

    results = bench_terrain(
        repeats=args.repeats, resolution_m=args.resolution, scene_path=args.scene, scan=args.scan
    )
    print(format_terrain(results))
    if args.json:
        print(json.dumps(results))
    return 0
