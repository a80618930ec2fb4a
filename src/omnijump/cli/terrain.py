"""``omnijump terrain show|segment|scan|map``: scenes, height maps and clouds, segmented."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from omnijump.files import check_output_path

INPUT_HELP = "a scene (.yaml), a height map (.npz) or a point cloud (.npy, .ply, .pcd)"


def register(commands: Any) -> None:
    group = commands.add_parser("terrain", help="scene files, height maps, scans, segmentation")
    sub = group.add_subparsers(title="terrain commands", metavar="COMMAND", required=True)

    show = sub.add_parser("show", help="draw the height map with surfaces, edges and heights")
    show.add_argument("input", type=Path, help=INPUT_HELP)
    show.add_argument("--out", type=Path, default=Path("terrain.png"), help="PNG file to write")
    _add_map_options(show)
    show.set_defaults(handler=run_show)

    seg = sub.add_parser("segment", help="flat surfaces and edges; --json ends with one object")
    seg.add_argument("input", type=Path, help=INPUT_HELP)
    seg.add_argument("--json", action="store_true", help="end with one JSON object")
    seg.add_argument(
        "--fit-sigmoids",
        action="store_true",
        help="fit eq. 9 (a, b, d) at the middle of every jumpable edge",
    )
    _add_map_options(seg)
    seg.set_defaults(handler=run_segment)

    scan = sub.add_parser("scan", help="simulated depth scan from the scene's start pose")
    scan.add_argument("scene", type=Path, help="a scene file (.yaml)")
    scan.add_argument(
        "--out", type=Path, default=Path("cloud.ply"), help="cloud file (.ply, .pcd or .npy)"
    )
    scan.add_argument("--seed", type=int, default=0, help="seed of the range noise")
    scan.add_argument("--ascii", action="store_true", help="write an ASCII .ply")
    scan.add_argument("--json", action="store_true", help="end with one JSON object")
    scan.set_defaults(handler=run_scan)

    hmap = sub.add_parser("map", help="write the height map of any input as .npz")
    hmap.add_argument("input", type=Path, help=INPUT_HELP)
    hmap.add_argument("--out", type=Path, default=Path("map.npz"), help=".npz file to write")
    _add_map_options(hmap)
    hmap.set_defaults(handler=run_map)


def _add_map_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--resolution",
        type=float,
        default=0.02,
        help="cell size (m) for scenes and clouds (an .npz keeps its own)",
    )


def _source(args: argparse.Namespace) -> Any:
    from omnijump.terrain.heightmap import check_resolution
    from omnijump.terrain.sources import load_source

    return load_source(args.input, check_resolution(args.resolution, "--resolution"))


def _describe(source: Any) -> str:
    hm = source.heightmap
    ny, nx = hm.shape
    line = f"{source.kind}: {nx} x {ny} cells of {hm.resolution_m * 100:g} cm"
    if source.gridding is not None:
        g = source.gridding
        line += (
            f"; {g.points_in} points, {g.points_outliers} outliers removed, "
            f"{100 * hm.observed_fraction:.1f} % of cells observed, filled by {g.fill_method}"
        )
    return line


def run_segment(args: argparse.Namespace) -> int:
    from omnijump.terrain.segment import segment

    source = _source(args)
    terrain = segment(source.heightmap)
    print(_describe(source))
    print(f"segmented in {terrain.timings_s['total'] * 1e3:.0f} ms")
    for s in terrain.surfaces:
        print(
            f"  surface {s.id:2d}  height {s.height_m:+.3f} m  area {s.area_m2:7.3f} m^2  "
            f"{len(s.polygon_world_m.exterior.coords) - 1} vertices"
        )
    for o in terrain.obstacles:
        print(f"  obstacle     top {o.top_height_m:+.3f} m  area {o.polygon_world_m.area:7.3f} m^2")
    out = terrain.to_dict()
    for e, d in zip(terrain.edges, out["edges"], strict=True):
        to = "wall" if e.to_surface is None else f"surface {e.to_surface}"
        kind = "jumpable" if e.jumpable else "not jumpable"
        print(
            f"  edge {e.from_surface:2d} -> {to:<10}  dh {e.height_diff_m:+.3f} m  "
            f"length {e.length_m:5.2f} m  {kind}"
        )
        if args.fit_sigmoids and e.jumpable:
            from omnijump.terrain.sigmoid_fit import fit_edge_sigmoid

            fit = fit_edge_sigmoid(terrain, e)
            d["sigmoid"] = fit.to_dict()
            t = fit.terrain
            print(
                f"      eq. 9: a {t.a_m:+.3f} m, b {t.b_m:+.3f} m, d {t.d:+.3f}, "
                f"gamma {t.gamma_per_m:g} /m (rms {fit.rms_m * 100:.1f} cm)"
            )
    check = terrain.check()
    ok = terrain.check_ok()
    out["check"] = {**{k: float(v) for k, v in check.__dict__.items()}, "ok": ok}
    print(f"  self-check   {'ok' if ok else 'FAILED'}: {check}")
    if args.json:
        print(json.dumps(out))
    return 0 if ok else 1


def run_show(args: argparse.Namespace) -> int:
    check_output_path(args.out, "--out", suffixes=(".png",))
    from omnijump.terrain.plot import plot_terrain
    from omnijump.terrain.segment import segment

    source = _source(args)
    terrain = segment(source.heightmap)
    title = source.scene.name if source.scene is not None else args.input.name
    path = plot_terrain(terrain, args.out, source.scene, title=title)
    print(_describe(source))
    print(f"wrote {path}")
    return 0


def run_scan(args: argparse.Namespace) -> int:
    from omnijump.terrain.cloud_files import CLOUD_SUFFIXES, save_cloud
    from omnijump.terrain.scan import scan_scene
    from omnijump.terrain.scene_file import load_scene

    check_output_path(args.out, "--out", suffixes=CLOUD_SUFFIXES, inputs=(args.scene,))
    scene = load_scene(args.scene)
    scan = scan_scene(scene, seed=args.seed)
    path = save_cloud(scan.cloud, args.out, ascii=args.ascii)
    summary = {
        **scan.to_dict(),
        "out": str(path),
        "viewpoint_world_m": scan.cloud.viewpoint_world_m,
    }
    print(
        f"scanned {scene.name}: {summary['points']} points from {summary['poses']} poses "
        f"({summary['rays']} rays, {summary['flying_pixels']} flying pixels)"
    )
    print(f"wrote {path}")
    if args.json:
        print(json.dumps(summary))
    return 0


def run_map(args: argparse.Namespace) -> int:
    check_output_path(args.out, "--out", suffixes=(".npz",), inputs=(args.input,))
    source = _source(args)
    print(_describe(source))
    print(f"wrote {source.heightmap.save(args.out)}")
    return 0
