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
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from omnijump.errors import InputFileError, InvalidInputError
from omnijump.files import atomic_write_text
from omnijump.geometry import FloatArray, JumpFrame, PoseTuple, wrap_angle_rad
from omnijump.jump.params import PARAM_NAMES, JumpParams
from omnijump.plan.coarse import CoarseConfig
from omnijump.robust.select import JumpSelector
from omnijump.robust.terrain_set import ClearanceMap, crossing_on_edge, footprint_samples
from omnijump.terrain.surfaces import Terrain

PLAN_FORMAT_VERSION = 1
POSE_TOLERANCE_M = 1e-6
GOAL_TOLERANCE_M = 0.05
VERIFY_STEP_M = 0.02
VERIFY_STEP_RAD = 0.05
JUMP_POSE_TOLERANCE_M = 0.005
JUMP_YAW_TOLERANCE_RAD = 1e-3
# A file keeps poses to 1e-5 m; a read jump's take-off and landing, derived again from the
# rounded frame and parameters, meet the rounded walks beside it to a few times that, so
# the walks beside a jump are held to it within this.
JUMP_END_TOLERANCE_M = 1e-4
HEIGHT_TOLERANCE_M = 0.01  # surfaces' heights as two segmentations of one scene may differ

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
        src = Path(path)
        try:
            data = json.loads(src.read_text())
        except FileNotFoundError:
            raise InputFileError(str(src), "file", str(src), "an existing plan file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputFileError(str(src), "file", type(exc).__name__, "a JSON plan") from None
        return plan_from_dict(data, str(src))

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
        problems: list[str] = []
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
    """Poses along a walk: every 2 cm and 0.05 rad, yaw turning the shorter way."""
    out = [np.array(waypoints[0])]
    for a, b in itertools.pairwise(waypoints):
        dyaw = wrap_angle_rad(b[2] - a[2])
        n = max(
            1, math.ceil(max(math.dist(a[:2], b[:2]) / VERIFY_STEP_M, abs(dyaw) / VERIFY_STEP_RAD))
        )
        t = np.linspace(0, 1, n + 1)[1:]
        out.append(
            np.column_stack([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * dyaw])
        )
    return np.vstack(out)


def walk_map(
    terrain: Terrain, surface: int, cache: dict[tuple[int, ...], ClearanceMap]
) -> ClearanceMap:
    """Clearance of the cells a walk on ``surface`` may use: that surface and those within
    a walk step of its height (kept in ``cache``)."""

    h0 = terrain.surfaces[surface].height_m
    step = CoarseConfig().max_walk_step_m
    allowed_ids = tuple(s.id for s in terrain.surfaces if abs(s.height_m - h0) <= step)
    if allowed_ids not in cache:
        hm = terrain.heightmap
        res = hm.resolution_m
        cache[allowed_ids] = ClearanceMap.from_mask(
            np.isin(terrain.labels, allowed_ids),
            hm.origin_m[0] + 0.5 * res,
            hm.origin_m[1] + 0.5 * res,
            res,
        )
    return cache[allowed_ids]


def walk_is_clear(cmap: ClearanceMap, waypoints: tuple[Pose, ...]) -> bool:
    """Whether the footprint stays clear along these waypoints (as `Plan.verify` checks)."""
    samples, cover = footprint_samples(0.0)
    return bool(np.all(cmap.footprint_clearance(interpolate_walk(waypoints), samples, cover) >= 0))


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
    cmap = walk_map(terrain, seg.surface, cache)
    poses = interpolate_walk(seg.waypoints)
    clear = cmap.footprint_clearance(poses, samples, cover)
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
    if selector is not None and not out:
        k = jump_edge_index(terrain, seg)
        if k is None:
            return [*out, "no edge of the terrain between these surfaces matches"]
        fa = selector.feasible_set(terrain, crossing_on_edge(terrain, k, frame.origin_world_m))
        x = np.array([[p.d_i_m, p.psi_i_rad, p.d_f_m, p.psi_f_rad]])
        if fa is None or float(fa.value(x)[0]) < -1e-6:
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


def _pose(value: Any, field_name: str, src: str, n: int = 3) -> Any:
    if not (
        isinstance(value, list)
        and len(value) == n
        and all(isinstance(v, int | float) and math.isfinite(v) for v in value)
    ):
        raise InputFileError(src, field_name, value, f"{n} finite numbers")
    return tuple(float(v) for v in value)


def plan_from_dict(data: Any, src: str = "<plan>") -> Plan:
    if not isinstance(data, dict):
        raise InputFileError(src, "plan", type(data).__name__, "a JSON object")
    if data.get("omnijump_plan") != PLAN_FORMAT_VERSION:
        raise InputFileError(
            src, "omnijump_plan", data.get("omnijump_plan"), f"version {PLAN_FORMAT_VERSION}"
        )
    raw = data.get("segments")
    if not isinstance(raw, list):
        raise InputFileError(src, "segments", raw, "a list")
    for i, s in enumerate(raw):
        if not isinstance(s, dict) or s.get("type") not in ("walk", "jump"):
            raise InputFileError(
                src,
                f"segments[{i}].type",
                s.get("type") if isinstance(s, dict) else s,
                "walk or jump",
            )
    # Walks first: a jump of an older file takes its surface heights from the walks beside it.
    walks: dict[int, WalkSegment] = {}
    for i, s in enumerate(raw):
        if s["type"] == "walk":
            with _reading(src, f"segments[{i}]"):
                walks[i] = _walk_from_dict(s, f"segments[{i}]", src)
    segs: list[Segment] = []
    for i, s in enumerate(raw):
        if i in walks:
            segs.append(walks[i])
            continue
        with _reading(src, f"segments[{i}]"):
            segs.append(
                _jump_from_dict(s, f"segments[{i}]", src, walks.get(i - 1), walks.get(i + 1))
            )
    return Plan(
        scene=str(data.get("scene", "")),
        start=_pose(data.get("start"), "start", src),
        goal=_pose(data.get("goal"), "goal", src, 2),
        segments=tuple(segs),
        stats=dict(data.get("stats") or {}),
    )


@contextmanager
def _reading(src: str, f: str) -> Iterator[None]:
    """A missing key or a wrong type in segment ``f`` as the file's error."""
    try:
        yield
    except InputFileError:
        raise
    except KeyError as exc:
        raise InputFileError(src, f"{f}.{exc.args[0]}", None, "a value") from None
    except (TypeError, ValueError) as exc:
        raise InputFileError(src, f, str(exc), "numbers where numbers belong") from None


def _walk_from_dict(s: dict[str, Any], f: str, src: str) -> WalkSegment:
    wps = s["waypoints"]
    if not isinstance(wps, list) or not wps:
        raise InputFileError(src, f"{f}.waypoints", wps, "a non-empty list of poses")
    return WalkSegment(
        int(s["surface"]),
        float(s["height_m"]),
        tuple(_pose(w, f"{f}.waypoints[{j}]", src) for j, w in enumerate(wps)),
    )


def _jump_from_dict(
    s: dict[str, Any], f: str, src: str, before: WalkSegment | None, after: WalkSegment | None
) -> JumpSegment:
    """A jump segment; its frame crosses the edge d_i along the normal from the stored
    take-off, and the stored poses must be where the parameters put them."""
    params = s["params"]
    if not isinstance(params, dict) or set(params) != set(PARAM_NAMES):
        raise InputFileError(src, f"{f}.params", params, f"an object with {', '.join(PARAM_NAMES)}")
    edge = s["edge"]
    if not isinstance(edge, list) or len(edge) != 2:
        raise InputFileError(src, f"{f}.edge", edge, "two points")
    ends = (_pose(edge[0], f"{f}.edge[0]", src, 2), _pose(edge[1], f"{f}.edge[1]", src, 2))
    if math.dist(*ends) < 1e-9:
        raise InputFileError(src, f"{f}.edge", edge, "two distinct points")
    jump = JumpParams(**{k: float(params[k]) for k in PARAM_NAMES})
    stored = {k: _pose(s[k], f"{f}.{k}", src) for k in ("takeoff", "landing")}
    heights = _jump_heights(s, f, src, jump.h_obs_m, before, after)
    on_edge = JumpFrame.on_edge(*ends, 0.0, *heights)
    nx, ny = on_edge.normal_world
    x0, y0, _ = stored["takeoff"]
    frame = replace(on_edge, origin_world_m=(x0 + jump.d_i_m * nx, y0 + jump.d_i_m * ny))
    seg = JumpSegment(
        int(s["from_surface"]), int(s["to_surface"]), ends, frame, jump, float(s["gamma_sigma"])
    )
    for k, want in (("takeoff", seg.takeoff), ("landing", seg.landing)):
        got = stored[k]
        if (
            math.dist(got[:2], want[:2]) > JUMP_POSE_TOLERANCE_M
            or abs(wrap_angle_rad(got[2] - want[2])) > JUMP_YAW_TOLERANCE_RAD
        ):
            raise InputFileError(
                src,
                f"{f}.{k}",
                list(got),
                f"the pose the parameters put across the edge normal, "
                f"[{want[0]:.5f}, {want[1]:.5f}, {want[2]:.5f}]",
            )
    return seg


def _jump_heights(
    s: dict[str, Any],
    f: str,
    src: str,
    h_obs_m: float,
    before: WalkSegment | None,
    after: WalkSegment | None,
) -> tuple[float, float]:
    """The take-off and landing surface heights of a jump: stored, or (files written before
    they were) those of the walks beside it, the other one h_obs away where one is missing."""
    if "heights_m" in s:
        h0, h1 = _pose(s["heights_m"], f"{f}.heights_m", src, 2)
        if abs(h1 - h0 - h_obs_m) > HEIGHT_TOLERANCE_M:
            raise InputFileError(
                src, f"{f}.heights_m", [h0, h1], f"heights h_obs = {h_obs_m} apart"
            )
        return h0, h1
    h_before = before.height_m if before is not None else math.nan
    h_after = after.height_m if after is not None else math.nan
    if math.isfinite(h_before):
        return h_before, h_after if math.isfinite(h_after) else h_before + h_obs_m
    if math.isfinite(h_after):
        return h_after - h_obs_m, h_after
    raise InputFileError(
        src, f"{f}.heights_m", None, "the two surface heights (no walk beside the jump has them)"
    )
