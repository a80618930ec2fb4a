"""The Plan: walk and jump segments, its versioned JSON file, and an independent check.

```json
{"omnijump_plan": 1, "scene": "lateral-jump", "start": [0.0, -0.03, 0.0], "goal": [2.0, 0.6],
 "segments": [
   {"type": "walk", "surface": 0, "height_m": 0.0, "waypoints": [[0.0, -0.03, 0.0], ...]},
   {"type": "jump", "from_surface": 0, "to_surface": 1, "edge": [[-0.5, 0.14], [3.5, 0.14]],
    "params": {"h_obs_m": 0.2, "d_i_m": 0.17, ...}, "takeoff": [x, y, yaw],
    "landing": [x, y, yaw], "heights_m": [0.0, 0.2], "gamma_sigma": 2.1}],
 "stats": {"planning_time_s": 0.02, "attempts": 1}}
```

Poses are CoM (x, y, yaw) in the world frame. A walk moves from waypoint to waypoint with
the yaw turning linearly (the shorter way) along each leg. A jump carries its `JumpFrame`
(the crossing, the edge normal, the two surface heights ``heights_m``); its take-off and
landing follow from the frame and the parameters, and are written to the file for readers.
`Plan.verify` recomputes what a plan promises from the terrain alone.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from omnijump.errors import InputFileError, InvalidInputError
from omnijump.files import FieldReader, atomic_write_text
from omnijump.geometry import FloatArray, JumpFrame, PoseTuple, wrap_angle_rad
from omnijump.jump.params import PARAM_NAMES, JumpParams
from omnijump.plan import kernels
from omnijump.plan.coarse import CoarseConfig, TerrainIndex
from omnijump.robust.select import JumpSelector
from omnijump.robust.terrain_set import ClearanceMap, crossing_on_edge, footprint_samples
from omnijump.terrain.surfaces import Terrain

PLAN_FORMAT_VERSION = 1
POSE_TOLERANCE_M = 1e-6
GOAL_TOLERANCE_M = 0.05
VERIFY_STEP_M = 0.02
VERIFY_STEP_RAD = 0.05
# A walk's clearance map covers its surfaces' cells and this much around them: every
# footprint sample of a pose whose centre lies on them (the footprint's half diagonal,
# 0.26 m) and more, where look-ups have the whole map's values.
WALK_WINDOW_PAD_M = 0.4
VERIFY_CHUNK = 4096  # poses whose footprints are checked at once
MAX_VERIFY_POSES = 500_000  # 10 km of walking at 2 cm (some 10 s to check): beyond any plan
JUMP_POSE_TOLERANCE_M = 0.005
JUMP_YAW_TOLERANCE_RAD = 1e-3
# A file keeps poses to 1e-5 m; a read jump's take-off and landing, derived again from the
# rounded frame and parameters, meet the rounded walks beside it to a few times that, so
# the walks beside a jump are held to it within this.
JUMP_END_TOLERANCE_M = 1e-4
HEIGHT_TOLERANCE_M = 0.01  # surfaces' heights as two segmentations of one scene may differ
# What a plan file may hold: far more than any plan needs, little enough to read and check
# in seconds (a walk of a million waypoints would take minutes and gigabytes to verify).
MAX_PLAN_BYTES = 10_000_000
MAX_JSON_DEPTH = 16  # a plan nests 5 deep
MAX_SEGMENTS = 1_000
MAX_WAYPOINTS = 10_000  # all walks together
MAX_COORD_M = 1e7  # beyond any map's coordinates, projected ones included
MAX_YAW_RAD = 1e4
MAX_PARAM = 100.0  # jump parameters and margins: any beyond this is nonsense
MAX_SURFACE_ID = 1_000_000
MAX_STATS = 100
MAX_TEXT = 200

Pose = PoseTuple


@dataclass(frozen=True)
class WalkSegment:
    surface: int
    height_m: float
    waypoints: tuple[Pose, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "walk",
            "surface": self.surface,
            "height_m": round(self.height_m, 5),
            "waypoints": [[round(v, 5) for v in w] for w in self.waypoints],
        }

    @property
    def length_m(self) -> float:
        w = np.array(self.waypoints)[:, :2]
        return float(np.sum(np.linalg.norm(np.diff(w, axis=0), axis=1))) if len(w) > 1 else 0.0


@dataclass(frozen=True)
class JumpSegment:
    """A jump: the edge it crosses, its jump frame there (the crossing point, the edge
    normal's yaw, both surface heights) and its parameters in that frame, from which the
    take-off and landing poses follow."""

    from_surface: int
    to_surface: int
    edge: tuple[tuple[float, float], tuple[float, float]]
    frame: JumpFrame
    params: JumpParams
    gamma_sigma: float

    @property
    def takeoff(self) -> Pose:
        return self.frame.takeoff_pose(self.params.d_i_m, self.params.psi_i_rad)

    @property
    def landing(self) -> Pose:
        return self.frame.landing_pose(self.params.d_f_m, self.params.psi_f_rad)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "jump",
            "from_surface": self.from_surface,
            "to_surface": self.to_surface,
            "edge": [[round(v, 5) for v in p] for p in self.edge],
            "params": {k: round(v, 5) for k, v in self.params.to_dict().items()},
            "takeoff": [round(v, 5) for v in self.takeoff],
            "landing": [round(v, 5) for v in self.landing],
            "heights_m": [
                round(self.frame.takeoff_height_m, 5),
                round(self.frame.landing_height_m, 5),
            ],
            "gamma_sigma": round(self.gamma_sigma, 4),
        }


Segment = WalkSegment | JumpSegment


@dataclass(frozen=True)
class Verification:
    ok: bool
    problems: tuple[str, ...]


@dataclass(frozen=True)
class Plan:
    scene: str
    start: Pose
    goal: tuple[float, float]
    segments: tuple[Segment, ...]
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def jumps(self) -> int:
        return sum(isinstance(s, JumpSegment) for s in self.segments)

    @property
    def path_length_m(self) -> float:
        total = 0.0
        for s in self.segments:
            if isinstance(s, WalkSegment):
                total += s.length_m
            else:
                total += math.dist(s.takeoff[:2], s.landing[:2])
        return total

    def to_dict(self) -> dict[str, Any]:
        return {
            "omnijump_plan": PLAN_FORMAT_VERSION,
            "scene": self.scene,
            "start": [round(v, 5) for v in self.start],
            "goal": [round(v, 5) for v in self.goal],
            "segments": [s.to_dict() for s in self.segments],
            "stats": self.stats,
        }

    def save(self, path: str | Path) -> Path:
        out = Path(path)
        if out.suffix != ".json":
            raise InvalidInputError("out", str(out), "a file name ending in .json")
        return atomic_write_text(out, json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        """Read and check a plan file (at most 10 MB of UTF-8 JSON)."""
        src = Path(path)
        name = str(src)
        if not src.is_file():  # a folder, a device (/dev/zero), a pipe: not a plan
            found = "not found" if not src.exists() else "not a regular file"
            raise InputFileError(name, "file", name, f"an existing plan file ({found})")
        try:
            with src.open("rb") as fh:  # at most one byte more than allowed, whatever it is
                raw = fh.read(MAX_PLAN_BYTES + 1)
        except OSError as exc:
            raise InputFileError(name, "file", exc.strerror, "a readable file") from None
        if len(raw) > MAX_PLAN_BYTES:
            raise InputFileError(
                name, "file", f"more than {MAX_PLAN_BYTES} bytes", "a plan file of at most 10 MB"
            )
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise InputFileError(name, "file", "undecodable bytes", "UTF-8 JSON") from None
        return parse_plan(text, name)

    # ------------------------------------------------------------------ checks
    def verify(
        self,
        terrain: Terrain,
        selector: Any | None = None,
        cache: dict[tuple[int, ...], ClearanceMap] | None = None,
        check_jfa: bool = True,
    ) -> Verification:
        """Recompute the plan's promises from the terrain (and J_FA, given a selector).

        Walks: every waypoint and every point along the legs (2 cm, 0.05 rad apart) keeps the
        standing footprint on the walk's surface (or surfaces within a walk step of it) and
        clear of everything else. Jumps: the frame lies on the named edge, turned to its
        normal, at the two surfaces' heights, and, with a selector, the parameters lie in
        J_FA. Start and goal: the first pose is the start, the last within 5 cm of the goal.
        ``cache`` keeps the clearance maps between calls on the same terrain. Without a
        ``selector`` the shipped classifier's is used for the J_FA check; ``check_jfa=False``
        leaves that check out (the planner, which took the jumps from J_FA itself).
        """
        cache = {} if cache is None else cache
        if (
            selector is None
            and check_jfa
            and any(isinstance(s, JumpSegment) for s in self.segments)
        ):
            selector = JumpSelector(warm=False)  # values only: no pyramids up front
        problems = _off_the_map(terrain, self)
        n_poses = sum(_walk_pose_count(terrain, s) for s in self.segments)
        if n_poses > MAX_VERIFY_POSES:
            # Walks across a vast map and back, thousands of times.
            problems.append(f"walks of {n_poses} poses, more than the {MAX_VERIFY_POSES} checked")
            return Verification(False, tuple(problems))
        samples, cover = footprint_samples(0.0)
        pose: Pose | None = None
        for i, seg in enumerate(self.segments):
            if isinstance(seg, WalkSegment):
                after_jump = i > 0 and isinstance(self.segments[i - 1], JumpSegment)
                tol = JUMP_END_TOLERANCE_M if after_jump else POSE_TOLERANCE_M
                if pose is not None and math.dist(pose[:2], seg.waypoints[0][:2]) > tol:
                    problems.append(f"segment {i}: walk does not start where the last ended")
                problems += [
                    f"segment {i}: {p}" for p in _check_walk(terrain, seg, samples, cover, cache)
                ]
                pose = seg.waypoints[-1]
            else:
                if pose is not None and math.dist(pose[:2], seg.takeoff[:2]) > JUMP_END_TOLERANCE_M:
                    problems.append(f"segment {i}: jump does not take off where the walk ended")
                problems += [f"segment {i}: {p}" for p in _check_jump(terrain, seg, selector)]
                pose = seg.landing
        if not self.segments:
            problems.append("no segments")
        else:
            first = self.segments[0]
            p0 = first.waypoints[0] if isinstance(first, WalkSegment) else first.takeoff
            if math.dist(p0[:2], self.start[:2]) > POSE_TOLERANCE_M:
                problems.append("the plan does not begin at the start")
            if pose is not None and math.dist(pose[:2], self.goal) > GOAL_TOLERANCE_M:
                problems.append(
                    f"the plan ends {math.dist(pose[:2], self.goal):.3f} m from the goal"
                )
        return Verification(not problems, tuple(problems))


def interpolate_walk(waypoints: tuple[Pose, ...]) -> FloatArray:
    """Poses along a walk: every 2 cm and 0.05 rad, yaw turning the shorter way.

    Each leg of n steps takes the fractions ``np.linspace(0, 1, n + 1)[1:]`` (k / n as
    linspace forms it, the last exactly 1), in one compiled loop (`kernels.walk_steps`)."""
    counts, turns = [], []
    for a, b in itertools.pairwise(waypoints):
        dyaw = wrap_angle_rad(b[2] - a[2])
        steps = max(math.dist(a[:2], b[:2]) / VERIFY_STEP_M, abs(dyaw) / VERIFY_STEP_RAD)
        counts.append(max(1, math.ceil(steps)))
        turns.append(dyaw)
    w = np.array(waypoints, dtype=np.float64).reshape(-1, 3)
    if not counts:
        return w[:1].copy()
    out: FloatArray = kernels.walk_steps(
        w, np.array(counts, dtype=np.intp), np.array(turns, dtype=np.float64)
    )
    return out


def walk_map(
    terrain: Terrain,
    surface: int,
    cache: dict[tuple[int, ...], ClearanceMap],
    index: TerrainIndex | None = None,
) -> ClearanceMap:
    """Clearance of the cells a walk on ``surface`` may use: that surface and those within
    a walk step of its height (kept in ``cache``, for this terrain). With the plan's
    ``index`` (of this terrain), the values come from `TerrainIndex.window_values`: once
    per plan for the same cells, and from an earlier plan's where its cache has them."""

    allowed_ids = walk_surfaces(terrain, surface)
    if allowed_ids not in cache:
        hm = terrain.heightmap
        res = hm.resolution_m
        x0, y0 = hm.origin_m[0] + 0.5 * res, hm.origin_m[1] + 0.5 * res
        if index is None:
            allowed = np.isin(terrain.labels, allowed_ids)
            rows, cols = _padded_box(allowed, WALK_WINDOW_PAD_M / res)
            window = allowed[rows, cols]
            cache[allowed_ids] = ClearanceMap.from_mask(window, x0, y0, res, cols.start, rows.start)
        else:
            if index.terrain is not terrain:
                raise ValueError("walk_map: the index is of another terrain")
            # The same window from the surfaces' boxes, the cells compared on it alone.
            rows, cols = _boxes_padded(index.boxes(), allowed_ids, terrain.labels.shape, res)
            window = np.isin(terrain.labels[rows, cols], allowed_ids)
            values = index.window_values(window, "walk_map")
            cache[allowed_ids] = ClearanceMap(values, x0, y0, res, cols.start, rows.start)
    return cache[allowed_ids]


def _padded_box(mask: NDArray[np.bool_], pad_cells: float) -> tuple[slice, slice]:
    """Rows and columns of the mask's set cells' bounding box, padded, within the mask.

    A clearance map on that window has the whole map's values at every cell of it: inside
    the allowed cells the nearest other cell lies in the ring around them, outside them the
    nearest allowed cell lies in the box. Beyond the window a look-up takes its border's
    value, negative as the whole map's is there."""
    ny, nx = mask.shape
    rows_any, cols_any = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(rows_any) == 0:
        return slice(0, ny), slice(0, nx)
    pad = math.ceil(pad_cells) + 1
    return (
        slice(max(0, int(rows_any[0]) - pad), min(ny, int(rows_any[-1]) + 1 + pad)),
        slice(max(0, int(cols_any[0]) - pad), min(nx, int(cols_any[-1]) + 1 + pad)),
    )


def _boxes_padded(
    boxes: NDArray[np.intp], ids: tuple[int, ...], shape: tuple[int, ...], res_m: float
) -> tuple[slice, slice]:
    """`_padded_box` of the cells of surfaces ``ids``, from their bounding boxes
    (`TerrainIndex.boxes`): the union of the boxes is the cells' box."""
    ny, nx = shape
    have = [boxes[i] for i in ids if 0 <= i < len(boxes) and boxes[i, 0] >= 0]
    if not have:
        return slice(0, ny), slice(0, nx)
    pad = math.ceil(WALK_WINDOW_PAD_M / res_m) + 1
    r0, r1 = min(int(b[0]) for b in have), max(int(b[1]) for b in have)
    c0, c1 = min(int(b[2]) for b in have), max(int(b[3]) for b in have)
    return (
        slice(max(0, r0 - pad), min(ny, r1 + pad)),
        slice(max(0, c0 - pad), min(nx, c1 + pad)),
    )


def walk_surfaces(terrain: Terrain, surface: int) -> tuple[int, ...]:
    """The surfaces a walk on ``surface`` may step on: those within a walk step of it."""
    h0 = terrain.surfaces[surface].height_m
    step = CoarseConfig().max_walk_step_m
    return tuple(s.id for s in terrain.surfaces if abs(s.height_m - h0) <= step)


def _on_map(terrain: Terrain, xy: FloatArray) -> NDArray[np.bool_]:
    """Whether each point (n, 2) lies on the height map (not beyond its outer cells)."""
    x0, x1, y0, y1 = terrain.heightmap.extent_m
    inside: NDArray[np.bool_] = (
        (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
    )
    return inside


def _label_at(terrain: Terrain, pose: Pose) -> int:
    i, j, _ = terrain.heightmap.cell_index(pose[0], pose[1])
    return int(terrain.labels[i, j])


def _off_the_map(terrain: Terrain, plan: Plan) -> list[str]:
    """Every position the plan names that is not on the map (where the terrain's look-ups
    would clamp to its edge and call anything fine)."""
    out = []
    for name, xy in (("the start", plan.start[:2]), ("the goal", plan.goal)):
        if not _on_map(terrain, np.array([xy]))[0]:
            out.append(f"{name} ({xy[0]:.6g}, {xy[1]:.6g}) is off the map")
    for i, seg in enumerate(plan.segments):
        if isinstance(seg, WalkSegment):
            named = [(f"waypoint {j}", w[:2]) for j, w in enumerate(seg.waypoints)]
        else:
            named = [("the take-off", seg.takeoff[:2]), ("the landing", seg.landing[:2])]
            named += [(f"edge point {j}", p) for j, p in enumerate(seg.edge)]
        off = [(n, p) for n, p in named if not _on_map(terrain, np.array([p]))[0]]
        if off:
            n, p = off[0]
            out.append(
                f"segment {i}: {n} ({p[0]:.6g}, {p[1]:.6g}) is off the map "
                f"({len(off)} of {len(named)} positions)"
            )
    return out


def _walk_pose_count(terrain: Terrain, seg: Segment) -> int:
    """How many poses `interpolate_walk` makes of a walk on the map (without making them)."""
    if not isinstance(seg, WalkSegment):
        return 0
    w = np.array(seg.waypoints)
    if not np.all(_on_map(terrain, w[:, :2])):
        return 0  # not interpolated
    if len(w) < 2:
        return len(w)
    d = np.hypot(np.diff(w[:, 0]), np.diff(w[:, 1]))
    dyaw = np.abs(np.mod(np.diff(w[:, 2]) + math.pi, 2 * math.pi) - math.pi)
    n = np.ceil(np.maximum(d / VERIFY_STEP_M, dyaw / VERIFY_STEP_RAD))
    return 1 + int(np.sum(np.maximum(n, 1.0)))


def walk_is_clear(cmap: ClearanceMap, waypoints: tuple[Pose, ...]) -> bool:
    """Whether the footprint stays clear along these waypoints (as `Plan.verify` checks)."""
    samples, cover = footprint_samples(0.0)
    return cmap.footprint_fits(interpolate_walk(waypoints), samples, cover)


def _check_walk(
    terrain: Terrain,
    seg: WalkSegment,
    samples: FloatArray,
    cover: float,
    cache: dict[tuple[int, ...], ClearanceMap],
) -> list[str]:
    if not (0 <= seg.surface < len(terrain.surfaces)):
        return [f"surface {seg.surface} does not exist"]
    if len(seg.waypoints) < 1:
        return ["no waypoints"]
    h = terrain.surfaces[seg.surface].height_m
    if abs(seg.height_m - h) > HEIGHT_TOLERANCE_M:
        return [f"the walk's height {seg.height_m:.3f} m is not its surface's, {h:.3f} m"]
    # Every pose between waypoints on the map is on it too (the map is convex); a footprint
    # may reach beyond it (the planner's paths along a map's border do).
    if not np.all(_on_map(terrain, np.array(seg.waypoints)[:, :2])):
        return []  # named by _off_the_map; the clearance there means nothing
    cmap = walk_map(terrain, seg.surface, cache)
    poses = interpolate_walk(seg.waypoints)
    if cmap.footprint_fits(poses, samples, cover):
        return []  # every pose clear: the clearances below would all be >= 0
    # In slices: the clearance of every footprint sample of every pose at once would take
    # gigabytes on a long walk.
    clear = np.concatenate(
        [
            cmap.footprint_clearance(poses[k : k + VERIFY_CHUNK], samples, cover)
            for k in range(0, len(poses), VERIFY_CHUNK)
        ]
    )
    bad = np.nonzero(clear < 0)[0]
    if len(bad):
        p = poses[bad[0]]
        return [
            f"footprint leaves the surface or meets an obstacle at ({p[0]:.3f}, {p[1]:.3f}, "
            f"{p[2]:.2f} rad), by {-clear[bad[0]]:.3f} m ({len(bad)} of {len(poses)} poses)"
        ]
    return []


def _check_jump(terrain: Terrain, seg: JumpSegment, selector: Any | None) -> list[str]:
    out: list[str] = []
    p, frame = seg.params, seg.frame
    if math.dist(*seg.edge) < 1e-9:
        return ["degenerate edge"]
    # The frame against the edge it names: turned to its normal (the right-hand normal of
    # start -> end, the terrain's convention), its origin on it.
    on_edge = JumpFrame.on_edge(*seg.edge, 0.0, frame.takeoff_height_m, frame.landing_height_m)
    if abs(wrap_angle_rad(frame.yaw_rad - on_edge.yaw_rad)) > 1e-3:
        out.append("the jump frame is not turned to the edge normal")
    start = np.asarray(seg.edge[0], dtype=float)
    d = np.asarray(seg.edge[1], dtype=float) - start
    c = np.asarray(frame.origin_world_m)
    t = float((c - start) @ d / float(d @ d))
    off = float(np.linalg.norm(start + t * d - c))
    if not (-1e-6 <= t <= 1 + 1e-6) or off > JUMP_POSE_TOLERANCE_M:
        out.append("the jump does not cross its edge")
    hs = [s.height_m for s in terrain.surfaces]
    if not (0 <= seg.from_surface < len(hs) and 0 <= seg.to_surface < len(hs)):
        return [*out, "jump names a surface that does not exist"]
    h_from, h_to = hs[seg.from_surface], hs[seg.to_surface]
    if abs(h_to - h_from - p.h_obs_m) > HEIGHT_TOLERANCE_M:
        out.append("h_obs does not match the two surfaces")
    if (
        abs(frame.takeoff_height_m - h_from) > HEIGHT_TOLERANCE_M
        or abs(frame.landing_height_m - h_to) > HEIGHT_TOLERANCE_M
    ):
        out.append("the jump frame's heights are not the two surfaces' heights")
    if out:
        return out
    k = jump_edge_index(terrain, seg)
    if k is None:
        return ["no edge of the terrain between these surfaces matches"]
    for name, surface, at in (
        ("take-off", seg.from_surface, seg.takeoff),
        ("landing", seg.to_surface, seg.landing),
    ):
        if _on_map(terrain, np.array([at[:2]]))[0] and _label_at(terrain, at) not in (
            walk_surfaces(terrain, surface)
        ):
            out.append(f"the {name} ({at[0]:.3f}, {at[1]:.3f}) is not on surface {surface}")
    if selector is not None and not out:
        fa = selector.feasible_set(terrain, crossing_on_edge(terrain, k, frame.origin_world_m))
        if fa is None or fa.margin_of(p) < -1e-6:
            out.append("the jump's parameters are not in J_FA")
    return out


def jump_edge_index(terrain: Terrain, seg: JumpSegment) -> int | None:
    """Index of the terrain edge a jump segment names (by its surfaces and end points)."""
    for k, e in enumerate(terrain.edges):
        if (
            e.from_surface == seg.from_surface
            and e.to_surface == seg.to_surface
            and math.dist(e.start_world_m, seg.edge[0]) < 1e-3
            and math.dist(e.end_world_m, seg.edge[1]) < 1e-3
        ):
            return k
    return None


class _PlanReader(FieldReader):
    """Walks the parsed JSON, converting values and naming the field of every mistake (the
    scene loader's rules: numbers are numbers, no unknown keys, bounded sizes)."""

    container = "a JSON object"
    root = "plan"
    max_number = MAX_COORD_M

    def index(self, value: Any, f: str) -> int:
        if type(value) is not int or not 0 <= value <= MAX_SURFACE_ID:
            raise self.fail(f, value, f"a surface index (an integer in [0, {MAX_SURFACE_ID}])")
        return value

    def numbers(self, value: Any, f: str, limits: tuple[float, ...]) -> tuple[float, ...]:
        n = len(limits)
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(f, value, f"a list of {n} numbers")
        pairs = enumerate(zip(value, limits, strict=True))
        return tuple(self.number(v, f"{f}[{i}]", lim) for i, (v, lim) in pairs)

    def pose(self, value: Any, f: str) -> Pose:
        x, y, yaw = self.numbers(value, f, (MAX_COORD_M, MAX_COORD_M, MAX_YAW_RAD))
        return (x, y, yaw)

    def point(self, value: Any, f: str) -> tuple[float, float]:
        x, y = self.numbers(value, f, (MAX_COORD_M, MAX_COORD_M))
        return (x, y)

    def stats(self, value: Any) -> dict[str, Any]:
        if not isinstance(value, dict) or len(value) > MAX_STATS:
            raise self.fail("stats", value, f"a JSON object of at most {MAX_STATS} entries")
        for key, v in value.items():
            scalar = v is None or isinstance(v, bool | str | int | float)
            if not scalar or (isinstance(v, str) and len(v) > MAX_TEXT):
                raise self.fail(f"stats.{key}", v, "a number, a short text, true, false or null")
            if isinstance(v, int | float) and not isinstance(v, bool):
                self.number(v, f"stats.{key}", math.inf)
        return dict(value)


def parse_plan(text: str, src: str = "<plan>") -> Plan:
    """Parse the text of a plan file; any problem is an `InputFileError` naming ``src``.

    The nesting is bounded before the parser sees the text (a plan is five levels deep;
    a file of ten thousand brackets would exhaust the parser's stack); duplicate keys and
    JSON's non-standard NaN and Infinity are refused while parsing."""
    depth = _json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise InputFileError(
            src, "JSON", f"nesting {depth} levels deep", f"at most {MAX_JSON_DEPTH} levels"
        )
    try:
        data = json.loads(text, object_pairs_hook=_unique_keys, parse_constant=_no_constant)
    except _PlanValueError as exc:
        raise InputFileError(src, exc.field, exc.value, exc.expected) from None
    except json.JSONDecodeError as exc:
        raise InputFileError(src, f"line {exc.lineno}", exc.msg, "valid JSON") from None
    # Whatever else the parser of untrusted text raises (an integer of 5000 digits, a
    # nesting the depth scan missed) is the file's fault.
    except (ValueError, RecursionError) as exc:
        raise InputFileError(src, "JSON", str(exc), "valid JSON") from None
    return plan_from_dict(data, src)


class _PlanValueError(ValueError):
    def __init__(self, field_name: str, value: Any, expected: str) -> None:
        super().__init__(field_name)
        self.field, self.value, self.expected = field_name, value, expected


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _PlanValueError(key, key, "no duplicate key")
        out[key] = value
    return out


def _no_constant(name: str) -> Any:
    raise _PlanValueError("JSON", name, "finite numbers (NaN and Infinity are not JSON)")


_JSON_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"')


def _json_depth(text: str) -> int:
    """How deep the brackets of ``text`` nest, strings left out (linear in its length)."""
    b = np.frombuffer(_JSON_STRING.sub('""', text).encode("utf-8", "replace"), dtype=np.uint8)
    if b.size == 0:
        return 0
    opens = (b == ord("[")) | (b == ord("{"))
    closes = (b == ord("]")) | (b == ord("}"))
    return int(np.max(np.cumsum(opens.astype(np.int64) - closes.astype(np.int64))))


def plan_from_dict(data: Any, src: str = "<plan>") -> Plan:
    """A `Plan` from parsed JSON (dicts, lists, numbers), every field checked."""
    r = _PlanReader(src)
    if not isinstance(data, dict):
        raise r.fail("plan", type(data).__name__, "a JSON object")
    # The version first: a newer file may carry keys this version does not know.
    version = data.get("omnijump_plan")
    if type(version) is not int or version != PLAN_FORMAT_VERSION:
        raise r.fail("omnijump_plan", version, f"version {PLAN_FORMAT_VERSION}")
    d = r.mapping(data, "", ("omnijump_plan", "segments", "start", "goal"), ("scene", "stats"))
    scene = d.get("scene", "")
    if not isinstance(scene, str) or len(scene) > MAX_TEXT:
        raise r.fail("scene", scene, f"a text of at most {MAX_TEXT} characters")
    raw = d["segments"]
    if not isinstance(raw, list) or len(raw) > MAX_SEGMENTS:
        raise r.fail("segments", raw, f"a list of at most {MAX_SEGMENTS} segments")
    for i, s in enumerate(raw):
        kind = s.get("type") if isinstance(s, dict) else s
        if not isinstance(s, dict) or kind not in ("walk", "jump"):
            raise r.fail(f"segments[{i}].type", kind, "walk or jump")
    n_waypoints = sum(len(s["waypoints"]) for s in raw if isinstance(s.get("waypoints"), list))
    if n_waypoints > MAX_WAYPOINTS:
        raise r.fail("segments", f"{n_waypoints} waypoints", f"at most {MAX_WAYPOINTS} in all")
    # Walks first: a jump of an older file takes its surface heights from the walks beside it.
    walks = {
        i: _walk_from_dict(r, s, f"segments[{i}]") for i, s in enumerate(raw) if s["type"] == "walk"
    }
    segs: list[Segment] = [
        walks[i]
        if i in walks
        else _jump_from_dict(r, s, f"segments[{i}]", walks.get(i - 1), walks.get(i + 1))
        for i, s in enumerate(raw)
    ]
    return Plan(
        scene=scene,
        start=r.pose(d["start"], "start"),
        goal=r.point(d["goal"], "goal"),
        segments=tuple(segs),
        stats=r.stats(d.get("stats", {})),
    )


def _walk_from_dict(r: _PlanReader, s: dict[str, Any], f: str) -> WalkSegment:
    r.mapping(s, f, ("type", "surface", "height_m", "waypoints"))
    wps = s["waypoints"]
    if not isinstance(wps, list) or not wps:
        raise r.fail(f"{f}.waypoints", wps, "a non-empty list of poses")
    return WalkSegment(
        r.index(s["surface"], f"{f}.surface"),
        r.number(s["height_m"], f"{f}.height_m"),
        tuple(r.pose(w, f"{f}.waypoints[{j}]") for j, w in enumerate(wps)),
    )


def _jump_from_dict(
    r: _PlanReader, s: dict[str, Any], f: str, before: WalkSegment | None, after: WalkSegment | None
) -> JumpSegment:
    """A jump segment; its frame crosses the edge d_i along the normal from the stored
    take-off, and the stored poses must be where the parameters put them."""
    required = ("type", "from_surface", "to_surface", "edge", "params", "takeoff", "landing")
    r.mapping(s, f, (*required, "gamma_sigma"), ("heights_m",))
    params = r.mapping(s["params"], f"{f}.params", PARAM_NAMES)
    edge = s["edge"]
    if not isinstance(edge, list) or len(edge) != 2:
        raise r.fail(f"{f}.edge", edge, "two points")
    ends = (r.point(edge[0], f"{f}.edge[0]"), r.point(edge[1], f"{f}.edge[1]"))
    if math.dist(*ends) < 1e-9:
        raise r.fail(f"{f}.edge", edge, "two distinct points")
    values = {k: r.number(params[k], f"{f}.params.{k}", MAX_PARAM) for k in PARAM_NAMES}
    try:
        jump = JumpParams(**values)
    except InvalidInputError as exc:  # beyond physical sense: the file's field, by name
        raise r.fail(f"{f}.params.{exc.field}", exc.value, exc.expected) from None
    stored = {k: r.pose(s[k], f"{f}.{k}") for k in ("takeoff", "landing")}
    heights = _jump_heights(r, s, f, jump.h_obs_m, before, after)
    on_edge = JumpFrame.on_edge(*ends, 0.0, *heights)
    nx, ny = on_edge.normal_world
    x0, y0, _ = stored["takeoff"]
    frame = replace(on_edge, origin_world_m=(x0 + jump.d_i_m * nx, y0 + jump.d_i_m * ny))
    seg = JumpSegment(
        r.index(s["from_surface"], f"{f}.from_surface"),
        r.index(s["to_surface"], f"{f}.to_surface"),
        ends,
        frame,
        jump,
        r.number(s["gamma_sigma"], f"{f}.gamma_sigma", MAX_PARAM),
    )
    for k, want in (("takeoff", seg.takeoff), ("landing", seg.landing)):
        got = stored[k]
        if (
            math.dist(got[:2], want[:2]) > JUMP_POSE_TOLERANCE_M
            or abs(wrap_angle_rad(got[2] - want[2])) > JUMP_YAW_TOLERANCE_RAD
        ):
            raise r.fail(
                f"{f}.{k}",
                list(got),
                f"the pose the parameters put across the edge normal, "
                f"[{want[0]:.5f}, {want[1]:.5f}, {want[2]:.5f}]",
            )
    return seg


def _jump_heights(
    r: _PlanReader,
    s: dict[str, Any],
    f: str,
    h_obs_m: float,
    before: WalkSegment | None,
    after: WalkSegment | None,
) -> tuple[float, float]:
    """The take-off and landing surface heights of a jump: stored, or (files written before
    they were) those of the walks beside it, the other one h_obs away where one is missing."""
    if "heights_m" in s:
        h0, h1 = r.point(s["heights_m"], f"{f}.heights_m")
        if abs(h1 - h0 - h_obs_m) > HEIGHT_TOLERANCE_M:
            raise r.fail(f"{f}.heights_m", [h0, h1], f"heights h_obs = {h_obs_m} apart")
        return h0, h1
    h_before = before.height_m if before is not None else math.nan
    h_after = after.height_m if after is not None else math.nan
    if math.isfinite(h_before):
        return h_before, h_after if math.isfinite(h_after) else h_before + h_obs_m
    if math.isfinite(h_after):
        return h_after - h_obs_m, h_after
    raise r.fail(
        f"{f}.heights_m", None, "the two surface heights (no walk beside the jump has them)"
    )
